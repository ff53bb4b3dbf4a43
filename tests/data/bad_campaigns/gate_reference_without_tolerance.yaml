# expect: steps.0.acceptance.0.reference = 0.5: needs a tolerance (the allowed difference)
# line: 8
name: bad
steps:
  - name: s
    procedure: fake
    acceptance:
      - {name: g, metric: value, reference: 0.5}
