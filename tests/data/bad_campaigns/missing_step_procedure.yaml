# expect: steps.0.procedure: required field missing
# line: 5
name: bad
steps:
  - name: s
    params: {mass_kg: 10}
