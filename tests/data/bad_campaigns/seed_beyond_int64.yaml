# expect: seed = 100000000000000000000: must be <= 9223372036854775807
# line: 4
name: bad
seed: 100000000000000000000
steps:
  - {name: s, procedure: fake}
