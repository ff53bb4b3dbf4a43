# expect: steps.0.params.frequency_hz = 300.0: must be <= 250; allowed: (0, 250] Hz
# line: 9
# procedures: project
name: bad
steps:
  - name: s
    procedure: free_vibration
    params:
      frequency_hz: 300.0
