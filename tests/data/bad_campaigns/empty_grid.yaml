# expect: steps.0.grid.product.mass_kg = []: must not be empty
# line: 9
name: bad
steps:
  - name: s
    procedure: fake
    grid:
      product:
        mass_kg: []
