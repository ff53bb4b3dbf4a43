# expect: steps.0.grid.product.mass_kg = 10: expected a list, got an integer
# line: 9
name: bad
steps:
  - name: s
    procedure: fake
    grid:
      product:
        mass_kg: 10
