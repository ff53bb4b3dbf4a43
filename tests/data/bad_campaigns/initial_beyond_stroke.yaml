# expect: steps.0.params.initial_displacement_mm = 45.0: must be inside the motors' stroke (< 40.0 mm)
# line: 9
# procedures: project
name: bad
steps:
  - name: free
    procedure: free_vibration
    params:
      initial_displacement_mm: 45.0
