# expect: steps.0 = 's': run 1 has the same inputs as run 0 of step 's'
# line: 5
name: bad
steps:
  - name: s
    procedure: fake
    grid:
      product:
        mass_kg: [10, 10]
