# expect: controller.safety.ramp_to_rest_s = 600.0: must be <= 60; allowed: (0, 60] s
# line: 6
name: bad
controller:
  safety:
    ramp_to_rest_s: 600.0
steps:
  - {name: s, procedure: fake}
