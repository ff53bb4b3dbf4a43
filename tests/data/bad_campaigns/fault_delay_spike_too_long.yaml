# expect: rig.faults.0.magnitude = 5000.0: must be in [0, 1000]
# line: 6
name: bad
rig:
  faults:
    - {kind: delay_spike, magnitude: 5000.0}
steps:
  - {name: s, procedure: fake}
