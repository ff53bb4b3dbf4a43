# expect: reference.s.value = -1.0: must be >= 0; allowed: [0, 100]
# line: 8
name: bad
steps:
  - {name: s, procedure: fake}
reference:
  s:
    value: -1.0
