# expect: invalid YAML: expected ',' or '}', but got '<stream end>'
# line: 6
name: bad
steps:
  - {name: s, procedure: fake
