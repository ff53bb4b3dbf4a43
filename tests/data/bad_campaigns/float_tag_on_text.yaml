# expect: steps.0.params.mass_kg: cannot read this value
# line: 8
name: bad
steps:
  - name: s
    procedure: fake
    params:
      mass_kg: !!float heavy
