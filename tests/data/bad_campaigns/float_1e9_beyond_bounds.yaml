# expect: rig.motor.bandwidth_hz = 1000000000.0: must be <= 1000; allowed: (0, 1000] Hz
# line: 6
name: bad
rig:
  motor:
    bandwidth_hz: 1e9
steps:
  - {name: s, procedure: fake}
