# expect: steps.0.parms: unknown field; allowed: name, procedure, params, rig, controller, grid, replicates
# line: 7
name: bad
steps:
  - name: s
    procedure: fake
    parms: {mass_kg: 1}
