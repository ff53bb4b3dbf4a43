# expect: rig.faults.0.at_s = -1.0: must be >= 0; allowed: [0, 86400] s
# line: 6
name: bad
rig:
  faults:
    - {kind: sensor_dropout, at_s: -1.0}
steps:
  - {name: s, procedure: fake}
