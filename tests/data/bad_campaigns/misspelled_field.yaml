# expect: rig.motr: unknown field; allowed: kind, motor, load_cell
# line: 5
name: bad
rig:
  motr:
    stroke_mm: 30
steps:
  - {name: s, procedure: fake}
