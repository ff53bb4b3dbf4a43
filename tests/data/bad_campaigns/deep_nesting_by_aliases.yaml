# expect: nested more than 20 levels deep once aliases are expanded
# line: 6
name: bad
steps: []
deep:
  a: &a [[[[[[[[[[[[1]]]]]]]]]]]]
  b: &b [[[[[[*a]]]]]]
  c: [[[[[[*b]]]]]]
