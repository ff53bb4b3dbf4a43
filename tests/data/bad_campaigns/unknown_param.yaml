# expect: steps.0.params.mass: unknown field; allowed: mass_kg, frequency_hz
# line: 8
name: bad
steps:
  - name: s
    procedure: fake
    params:
      mass: 10
