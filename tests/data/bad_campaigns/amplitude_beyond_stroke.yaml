# expect: steps.0.params.amplitude_mm = 10.0: must be inside the motors' stroke (< 8.0 mm)
# line: 11
# procedures: project
name: bad
rig:
  motor: {stroke_mm: 8.0}
steps:
  - name: sweep
    procedure: sine_sweep
    params:
      amplitude_mm: 10.0
