# expect: steps.0.rig.specimen.mass_kg = -2.974: must be > 0
# line: 10
# procedures: project
name: bad
steps:
  - name: viv
    procedure: viv
    rig:
      specimen:
        mass_kg: -2.974
