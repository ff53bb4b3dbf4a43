# expect: rig.specimen.span_m = 100.0: must be <= 10; allowed: (0, 10] m
# line: 6
name: bad
rig:
  specimen:
    span_m: 100.0
steps:
  - {name: s, procedure: fake}
