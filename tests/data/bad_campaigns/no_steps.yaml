# expect: steps = []: must not be empty
# line: 4
name: bad
steps: []
