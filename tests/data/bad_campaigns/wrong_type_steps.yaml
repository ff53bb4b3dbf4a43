# expect: steps = {'name': 's', 'procedure': 'fake'}: expected a list, got a mapping
# line: 4
name: bad
steps:
  name: s
  procedure: fake
