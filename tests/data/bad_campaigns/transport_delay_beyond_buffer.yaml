# expect: rig.motor.transport_delay_ms = 300.0: transport delay (with delay spikes) must be at most 250 ms
# line: 7
# procedures: project
name: bad
rig:
  motor:
    transport_delay_ms: 300.0
steps:
  - name: decay
    procedure: free_vibration
