# expect: include.0 = '/etc/passwd': must name a campaign file (*.yaml or *.yml)
# line: 6
# absent: root:
name: bad
include:
  - /etc/passwd
