# Thesis section 3.2: the model held still at 10 m/s (Ti < 1 %), 60 s at 500 Hz averaged,
# coefficients by Eq. 3.3.
procedure: force_balance
description: Force balance of the held model (thesis 3.2, Tables 3.2-3.3, Fig 3.9)
params:
  wind_speed_m_s: 10.0
  attack_angle_deg: 0.0
  duration_s: 60.0
  settle_s: 1.0
