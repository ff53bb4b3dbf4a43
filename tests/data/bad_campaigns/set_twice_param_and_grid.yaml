# expect: steps.0.params.mass_kg = 20: is also varied by steps.0.grid.product.mass_kg: set it in one place
# line: 8
name: bad
steps:
  - name: s
    procedure: fake
    params:
      mass_kg: 20
    grid:
      product:
        mass_kg: [10, 20]
