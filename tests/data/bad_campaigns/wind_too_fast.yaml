# expect: rig.tunnel.wind_speed_m_s = 30.0: must be <= 23
# line: 6
name: bad
rig:
  tunnel:
    wind_speed_m_s: 30.0
steps:
  - {name: s, procedure: fake}
