# expect: steps.0.params.frequency_hz = 200.0: dt/T_n must be < 1/pi
# line: 7
name: bad
steps:
  - name: s
    procedure: fake
    params: {frequency_hz: 200.0}
