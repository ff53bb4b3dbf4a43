# expect: steps.0.grid.zip.mass_kg = []: must not be empty
# line: 9
name: bad
steps:
  - name: s
    procedure: fake
    grid:
      zip:
        mass_kg: []
