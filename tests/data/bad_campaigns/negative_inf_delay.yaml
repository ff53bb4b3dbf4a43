# expect: rig.load_cell.delay_ms = -inf: must be a finite number
# line: 6
name: bad
rig:
  load_cell:
    delay_ms: -.inf
steps:
  - {name: s, procedure: fake}
