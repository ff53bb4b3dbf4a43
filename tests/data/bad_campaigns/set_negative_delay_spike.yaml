# expect: rig.faults.0.magnitude = -3: must be in [0, 1000]: a delay_spike
# args: --set 'rig.faults=[{kind: delay_spike, magnitude: -3}]'
# starts: --set rig.faults=[{kind: delay_spike, magnitude: -3}]:
name: bad
steps:
  - {name: s, procedure: fake}
