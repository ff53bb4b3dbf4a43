# expect: rig.motor.transport_delay_ms = 2000: must be <= 1000; allowed: [0, 1000] ms
# line: 6
name: bad
rig:
  motor:
    transport_delay_ms: 2000
steps:
  - {name: s, procedure: fake}
