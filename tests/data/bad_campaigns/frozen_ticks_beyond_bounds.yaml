# expect: controller.safety.frozen_ticks = 1000000: must be <= 100000; allowed: [0, 100000]
# line: 6
name: bad
controller:
  safety:
    frozen_ticks: 1000000
steps:
  - {name: s, procedure: fake}
