# expect: steps.0.rig.tunnel.windspeed_ms: unknown field; allowed: wind_speed_ms, attack_angle_deg
# line: 9
name: bad
steps:
  - name: s
    procedure: fake
    rig:
      tunnel:
        windspeed_ms: 3.0
