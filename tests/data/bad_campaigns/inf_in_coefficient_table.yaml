# expect: rig.tunnel.coefficients.cd.2 = inf: must be a finite number
# line: 7
name: bad
rig:
  tunnel:
    coefficients:
      cd: [0.3, 0.3, .Inf, 0.3, 0.3]
steps:
  - {name: s, procedure: fake}
