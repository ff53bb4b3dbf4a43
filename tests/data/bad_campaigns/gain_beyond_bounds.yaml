# expect: controller.compensation.kp = 100000.0: must be <= 1000; allowed: [0, 1000]
# line: 6
name: bad
controller:
  compensation:
    kp: 1.0e5
steps:
  - {name: s, procedure: fake}
