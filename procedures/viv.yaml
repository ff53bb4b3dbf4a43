# Thesis section 4.2: 15 kg, 3 Hz heave model in the tunnel, wind speed raised to 6 m/s; the
# amplitude at each speed gives the VA curve (Fig 4.7).
procedure: viv
description: Vortex-induced vibration, one run per wind speed (thesis 4.2, Table 4.2, Fig 4.7)
params:
  mass_kg: 15.0
  frequency_hz: 3.0
  damping_pct: 1.2
  wind_speed_m_s: 1.8
  initial_displacement_mm: 1.0
  duration_s: 90.0
  measure_s: 20.0
  correct_sensor_skew: true
  compensation: improved_aic
  pretest_step: viv_pretest
