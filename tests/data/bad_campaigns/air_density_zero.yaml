# expect: rig.tunnel.air_density = 0.0: must be > 0; allowed: (0, 10]
# line: 6
name: bad
rig:
  tunnel:
    air_density: 0.0
steps:
  - {name: s, procedure: fake}
