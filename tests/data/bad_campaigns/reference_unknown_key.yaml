# expect: reference.s.valeu: unknown field; allowed: value
# line: 8
name: bad
steps:
  - {name: s, procedure: fake}
reference:
  s:
    valeu: 1.0
