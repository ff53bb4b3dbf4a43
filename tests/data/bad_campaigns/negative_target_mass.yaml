# expect: steps.0.grid.product.mass_kg.1 = -15.0: must be > 0
# line: 10
# procedures: project
name: bad
steps:
  - name: free
    procedure: free_vibration
    grid:
      product:
        mass_kg: [60.0, -15.0]
