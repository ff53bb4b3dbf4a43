# expect: include = []: must be a non-empty list of campaign file names
# line: 4
name: bad
include: []
