# expect: rig.tunnel.coefficients = {'attack_angle_deg': [-3.0, 0.0, 3.0], 'cd'
# line: 6
name: bad
rig:
  tunnel:
    coefficients:
      attack_angle_deg: [-3.0, 0.0, 3.0]
      cd: [0.25, 0.24]
      cl: [-0.3, 0.0, 0.3]
      cm: [0.03, 0.0, -0.03]
steps:
  - {name: s, procedure: fake}
