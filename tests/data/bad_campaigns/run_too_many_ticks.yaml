# expect: steps.0.params.duration_s = 3600.0: makes a run of 360250000 ticks at dt_s = 1e-05 s; allowed: at most 16777216 ticks (167.772 s at this dt_s)
# line: 12
# procedures: project
name: bad
controller:
  dt_s: 1.0e-5
steps:
  - name: free
    procedure: free_vibration
    params:
      frequency_hz: 3.0
      duration_s: 3600
