# expect: steps.0.grid.prodcut: unknown field; allowed: product, zip
# line: 8
name: bad
steps:
  - name: s
    procedure: fake
    grid:
      prodcut:
        mass_kg: [10]
