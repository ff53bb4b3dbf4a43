# expect: steps.0.params.frequencies_hz.2 = 200.0: dt/T_n = 0.400 must be < 1/pi (Eq. 2.6): f < 159.2 Hz
# line: 9
# procedures: project
name: bad
steps:
  - name: sweep
    procedure: sine_sweep
    params:
      frequencies_hz: [1.0, 2.0, 200.0]
