# expect: rig.faults.0.magnitude = nan: must be a finite number
# line: 6
name: bad
rig:
  faults:
    - {kind: sensor_spike, magnitude: .nan}
steps:
  - {name: s, procedure: fake}
