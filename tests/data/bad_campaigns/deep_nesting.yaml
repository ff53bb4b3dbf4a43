# expect: nested more than 20 levels deep
# line: 7
name: bad
steps:
  - name: s
    procedure: fake
    params: {x: [[[[[[[[[[[[[[[[[[[[[[[[[[[[[[1]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]}
