# expect: rig.motor.carriage_mass_kg = -1.2: must be > 0; allowed: (0, 1000] kg
# line: 6
name: bad
rig:
  motor:
    carriage_mass_kg: -1.2
steps:
  - {name: s, procedure: fake}
