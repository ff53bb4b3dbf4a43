# expect: steps.0.params.mass_kg = True: expected a number, got a boolean
# line: 8
name: bad
steps:
  - name: s
    procedure: fake
    params:
      mass_kg: true
