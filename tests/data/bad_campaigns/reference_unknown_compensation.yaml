# expect: reference.sweep.nrms_pct.improved = 'improved': must be one of
# line: 11
# procedures: project
name: bad
steps:
  - name: sweep
    procedure: sine_sweep
reference:
  sweep:
    nrms_pct:
      improved: 0.86
