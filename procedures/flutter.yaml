# Beyond the thesis: flutter of a heave-pitch section (its recommendations for further study name
# multi-mode response). One run per wind speed: the model released from a heave and a pitch, the
# coupled decay identified by ERA. The default target puts a flat plate's flutter near 16 m/s.
procedure: flutter
description: Flutter of a heave-pitch section over wind speed (coupled modes by ERA, flutter speed)
params:
  mass_kg: 30.0
  inertia_kgm2: 0.3
  frequency_heave_hz: 0.75
  frequency_pitch_hz: 1.5
  damping_heave_pct: 0.5
  damping_pitch_pct: 0.5
  wind_speed_m_s: 0.0
  initial_heave_mm: 5.0
  initial_pitch_deg: 0.5
  duration_s: 60.0
  settle_s: 1.0
  lead_in_s: 2.0
  hold_s: 0.5
  release_s: 0.04
