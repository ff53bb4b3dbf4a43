# expect: steps.0.params.mass_kg = nan: must be a finite number (not .nan or .inf)
# line: 8
name: bad
steps:
  - name: s
    procedure: fake
    params:
      mass_kg: .nan
