# expect: steps.0.rig.load_cell.noise_n = 0.01: is also varied by steps.0.grid.zip.rig.load_cell.noise_n: set it in one place
# line: 9
name: bad
steps:
  - name: s
    procedure: fake
    rig:
      load_cell:
        noise_n: 0.01
    grid:
      zip:
        rig.load_cell.noise_n: [0.02, 0.03]
