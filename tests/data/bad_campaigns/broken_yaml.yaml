# expect: invalid YAML
# line: 6
name: bad
steps:
  - name: s
   procedure: fake
