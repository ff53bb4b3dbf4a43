# expect: invalid YAML
# line: 8
name: bad
steps:
  - name: s
    procedure: fake
    params:
      <<: 3
