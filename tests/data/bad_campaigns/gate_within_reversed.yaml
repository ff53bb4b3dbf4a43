# expect: steps.0.acceptance.0.within = [2.0, 1.0]: must be [lo, hi] with lo < hi
# line: 8
name: bad
steps:
  - name: s
    procedure: fake
    acceptance:
      - {name: g, metric: value, within: [2.0, 1.0]}
