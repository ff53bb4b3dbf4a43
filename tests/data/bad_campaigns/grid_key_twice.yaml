# expect: steps.0.grid.product.params.mass_kg: varies params.mass_kg again (already varied by product.mass_kg)
# line: 10
name: bad
steps:
  - name: s
    procedure: fake
    grid:
      product:
        mass_kg: [10, 20]
        params.mass_kg: [30]
