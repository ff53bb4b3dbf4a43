# expect: expected a mapping, got null
# line: 1
