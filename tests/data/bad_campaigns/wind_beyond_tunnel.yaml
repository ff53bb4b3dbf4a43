# expect: steps.0.grid.product.wind_speed_m_s.1 = 25.0: must be <= 23
# line: 10
# procedures: project
name: bad
steps:
  - name: balance
    procedure: force_balance
    grid:
      product:
        wind_speed_m_s: [10.0, 25.0]
