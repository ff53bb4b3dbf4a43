# expect: rig.faults.0.magnitude = -1000000.0: must be in [-100000, 100000]
# line: 6
name: bad
rig:
  faults:
    - {kind: load_cell_overload, magnitude: -1.0e6}
steps:
  - {name: s, procedure: fake}
