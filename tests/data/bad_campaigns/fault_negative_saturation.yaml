# expect: rig.faults.0.magnitude = -5.0: must be in [0, 100000]: a motor_saturation
# line: 6
name: bad
rig:
  faults:
    - {kind: motor_saturation, magnitude: -5.0}
steps:
  - {name: s, procedure: fake}
