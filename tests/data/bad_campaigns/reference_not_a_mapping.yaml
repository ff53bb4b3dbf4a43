# expect: reference = [1, 2]: expected a mapping, got a list
# line: 6
name: bad
steps:
  - {name: s, procedure: fake}
reference: [1, 2]
