# expect: rig.tunnel.attack_angle_deg = 3.0: is ignored: force_balance sets the tunnel from params.attack_angle_deg (here 0); set that instead
# line: 9
# procedures: project
name: bad
steps:
  - name: balance
    procedure: force_balance
    rig:
      tunnel: {attack_angle_deg: 3.0}
