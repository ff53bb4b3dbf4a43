# expect: seed = -1: must be >= 0
# line: 4
name: bad
seed: -1
steps:
  - {name: s, procedure: fake}
