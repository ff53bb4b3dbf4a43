# expect: steps.0.grid.product.replicate.0 = 20000: must be <= 10000; allowed: [0, 10000]
# line: 10
# procedures: project
name: bad
steps:
  - name: s
    procedure: free_vibration
    grid:
      product:
        replicate: [20000]
