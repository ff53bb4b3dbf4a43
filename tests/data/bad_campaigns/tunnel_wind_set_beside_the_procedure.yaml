# expect: rig.tunnel.wind_speed_m_s = 12.0: is ignored: force_balance sets the tunnel from params.wind_speed_m_s (here 10); set that instead
# line: 8
# procedures: project
name: bad
rig:
  tunnel:
    # force_balance holds the model in the wind its own parameters name
    wind_speed_m_s: 12.0
steps:
  - name: balance
    procedure: force_balance
