# expect: controller.compensation.indicator_unit_m = 2.0: must be <= 1; allowed: (0, 1] m
# line: 6
name: bad
controller:
  compensation:
    indicator_unit_m: 2.0
steps:
  - {name: s, procedure: fake}
