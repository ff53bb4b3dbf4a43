# expect: steps.0.grid.product.mass_kg.1 = nan: must be a finite number
# line: 9
name: bad
steps:
  - name: s
    procedure: fake
    grid:
      product:
        mass_kg: [10.0, .NaN]
