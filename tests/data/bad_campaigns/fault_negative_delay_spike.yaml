# expect: rig.faults.0.magnitude = -20.0: must be in [0, 1000]: a delay_spike
# line: 6
name: bad
rig:
  faults:
    - {kind: delay_spike, magnitude: -20.0}
steps:
  - {name: s, procedure: fake}
