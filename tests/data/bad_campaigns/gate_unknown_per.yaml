# expect: steps.0.acceptance.0.per = 'step': 
# line: 8
name: bad
steps:
  - name: s
    procedure: fake
    acceptance:
      - {name: g, metric: value, at_most: 1.0, per: step}
