# expect: rig.specimen.mass_kg = -3: must be > 0
# line: 6
name: bad
rig:
  specimen:
    mass_kg: -3
steps:
  - {name: s, procedure: fake}
