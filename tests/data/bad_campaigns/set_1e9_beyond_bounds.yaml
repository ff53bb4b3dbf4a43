# expect: rig.load_cell.range_n = 1000000000.0: must be <= 100000
# args: --set rig.load_cell.range_n=1e9
# starts: --set rig.load_cell.range_n=1e9:
name: bad
steps:
  - {name: s, procedure: fake}
