# expect: steps.0.rig.tunnel.windspeed_m_s: unknown field; allowed: wind_speed_m_s, attack_angle_deg
# line: 9
name: bad
steps:
  - name: s
    procedure: fake
    rig:
      tunnel:
        windspeed_m_s: 3.0
