# expect: rig.load_cell.delay_ms = 0.2: must be at least half a tick (1 ms)
# line: 7
# procedures: project
name: bad
rig:
  load_cell:
    delay_ms: 0.2
steps:
  - name: decay
    procedure: free_vibration
