# expect: rig.motor.stroke_mm = 5000.0: must be <= 1000; allowed: (0, 1000] mm
# line: 6
name: bad
rig:
  motor:
    stroke_mm: 5000.0
steps:
  - {name: s, procedure: fake}
