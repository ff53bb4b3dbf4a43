# expect: seed: duplicate key
# line: 5
name: bad
seed: 1
seed: 2
steps:
  - {name: s, procedure: fake}
