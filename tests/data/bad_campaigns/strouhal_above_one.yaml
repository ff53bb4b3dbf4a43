# expect: rig.tunnel.strouhal = 2.0: must be <= 1; allowed: (0, 1]
# line: 6
name: bad
rig:
  tunnel:
    strouhal: 2.0
steps:
  - {name: s, procedure: fake}
