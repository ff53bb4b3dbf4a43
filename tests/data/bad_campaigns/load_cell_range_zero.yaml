# expect: rig.load_cell.range_n = 0.0: must be > 0; allowed: (0, 100000] N
# line: 6
name: bad
rig:
  load_cell:
    range_n: 0.0
steps:
  - {name: s, procedure: fake}
