# expect: controller.dt_s = 0.5: must be <= 0.1
# line: 5
name: bad
controller:
  dt_s: 0.5
steps:
  - {name: s, procedure: fake}
