# expect: controller.dt_s = 1e-06: must be >= 1e-05; allowed: [1e-05, 0.1] s
# line: 5
name: bad
controller:
  dt_s: 1.0e-6
steps:
  - {name: s, procedure: fake}
