# expect: rig.tunnel.coefficients.cl.4 = 50.0: must be <= 10; allowed: [-10, 10]
# line: 7
name: bad
rig:
  tunnel:
    coefficients:
      cl: [-0.4, -0.3, 0.0, 0.3, 50.0]
steps:
  - {name: s, procedure: fake}
