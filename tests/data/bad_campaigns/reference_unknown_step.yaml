# expect: reference.nope: no step named 'nope'; steps: s
# line: 7
name: bad
steps:
  - {name: s, procedure: fake}
reference:
  nope: {value: 1.0}
