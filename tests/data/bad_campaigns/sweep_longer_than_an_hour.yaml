# expect: steps.0.params.segment_s = 1000.0: 4 segments of 1000 s make a 4000 s sweep; at most 3600 s
# line: 9
# procedures: project
name: bad
steps:
  - name: s
    procedure: sine_sweep
    params:
      segment_s: 1000.0
