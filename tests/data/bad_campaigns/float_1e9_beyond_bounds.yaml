# expect: rig.motor.bandwidth_hz = 1000000000.0: must be <= 10000; allowed: (0, 10000] Hz
# line: 6
name: bad
rig:
  motor:
    bandwidth_hz: 1e9
steps:
  - {name: s, procedure: fake}
