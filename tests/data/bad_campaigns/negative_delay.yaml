# expect: rig.motor.transport_delay_ms = -2.0: must be >= 0
# line: 6
name: bad
rig:
  motor:
    transport_delay_ms: -2.0
steps:
  - {name: s, procedure: fake}
