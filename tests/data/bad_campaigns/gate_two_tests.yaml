# expect: steps.0.acceptance.0: gives at_most, reference; give exactly one of at_most, at_least, within, reference, against
# line: 8
name: bad
steps:
  - name: s
    procedure: fake
    acceptance:
      - {name: g, metric: value, at_most: 1.0, reference: 0.5, tolerance: 0.1}
