# expect: steps.0.grid.zip.damping_pct: has 1 values; zipped lists must have equal lengths
# line: 10
name: bad
steps:
  - name: s
    procedure: fake
    grid:
      zip:
        mass_kg: [10, 20]
        damping_pct: [1]
