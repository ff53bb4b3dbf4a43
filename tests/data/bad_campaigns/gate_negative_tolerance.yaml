# expect: steps.0.acceptance.0.tolerance = -0.1: must be > 0
# line: 8
name: bad
steps:
  - name: s
    procedure: fake
    acceptance:
      - {name: g, metric: value, against: other, tolerance: -0.1}
