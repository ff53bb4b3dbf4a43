# expect: steps.0.params.frequency_hz = 9.0: dt/T_n = 0.360 must be < 1/pi (Eq. 2.6): f < 8.0 Hz
# line: 11
# procedures: project
name: bad
controller:
  dt_s: 0.04
steps:
  - name: free
    procedure: free_vibration
    params:
      frequency_hz: 9.0
