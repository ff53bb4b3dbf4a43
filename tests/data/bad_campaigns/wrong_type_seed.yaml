# expect: seed = 'forty-two': expected an integer, got a string
# line: 4
name: bad
seed: forty-two
steps:
  - {name: s, procedure: fake}
