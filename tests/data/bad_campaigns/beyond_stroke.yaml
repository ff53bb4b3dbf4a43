# expect: steps.0.grid.product.initial_mm.1 = 45.0: must be inside the stroke (< 40.0 mm)
# line: 11
name: bad
steps:
  - name: s
    procedure: fake
    grid:
      product:
        initial_mm:
          - 5
          - 45
