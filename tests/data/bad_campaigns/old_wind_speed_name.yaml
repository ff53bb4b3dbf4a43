# expect: steps.0.params.wind_speed_ms: unknown field; allowed: replicate, wind_speed_m_s, attack_angle_deg, duration_s, settle_s; renamed wind_speed_m_s (a speed ends in _m_s, _ms is milliseconds)
# line: 9
# procedures: project
name: bad
steps:
  - name: s
    procedure: force_balance
    params:
      wind_speed_ms: 3.0
