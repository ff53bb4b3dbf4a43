# expect: include.0 = 'included/secrets.yml': is not a campaign file
# line: 6
# absent: hunter2
name: bad
include:
  - included/secrets.yml
