# expect: rig.motor.velocity_bandwidth_hz = 0: must be > 0; allowed: (0, 10000] Hz
# line: 6
name: bad
rig:
  motor:
    velocity_bandwidth_hz: 0
steps:
  - {name: s, procedure: fake}
