# Thesis section 4.1: free vibration without wind, force feedback with inertial-force removal
# (Eq. 2.2) and Improved AIC, 60 s per test, released at rest from the initial displacement.
procedure: free_vibration
description: Free vibration with force feedback, no wind (thesis 4.1, Table 4.1, Figs 4.2-4.4)
params:
  mass_kg: 60.0
  frequency_hz: 3.0
  damping_pct: 0.2
  initial_displacement_mm: 10.0   # thesis "0.01 mm": 10 mm (DESIGN.md section 6)
  duration_s: 60.0
  lead_in_s: 2.0
  hold_s: 0.5
  release_s: 0.04
  force_feedback: true
  compensation: improved_aic
  start_fraction: 0.9
  end_fraction: 0.2
