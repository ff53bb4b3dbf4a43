# expect: steps.0.params.frequency_hz = 0.0: must be > 0
# line: 9
# procedures: project
name: bad
steps:
  - name: free
    procedure: free_vibration
    params:
      frequency_hz: 0.0
