# expect: rig.motor.stroke_mm = inf: must be a finite number
# line: 6
name: bad
rig:
  motor:
    stroke_mm: .inf
steps:
  - {name: s, procedure: fake}
