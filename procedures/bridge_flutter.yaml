# Beyond the thesis: flutter of N modes of a full bridge seen through one section (issue 16, part 2).
# One run per wind speed: the modes released from their initial modal displacements, the section's
# heave and pitch (the sum of the modes) identified by ERA. The default is a deck section at a third
# of the span: 1st vertical bending, 1st torsion, 2nd vertical bending; a flat plate flutters near 14 m/s.
procedure: bridge_flutter
description: Flutter of a bridge's modes through a section over wind speed (modes by ERA, flutter speed)
params:
  modes:
    - {name: vertical_1, mass_kg: 30.0, frequency_hz: 0.6, damping_pct: 0.5, heave_m_per_m: 0.866, pitch_rad_per_m: 0.0, initial_mm: 5.0}
    - {name: torsion_1, mass_kg: 0.3, frequency_hz: 1.5, damping_pct: 0.5, heave_m_per_m: 0.0, pitch_rad_per_m: 0.866, initial_mm: 10.0}
    - {name: vertical_2, mass_kg: 30.0, frequency_hz: 1.1, damping_pct: 0.5, heave_m_per_m: 0.866, pitch_rad_per_m: 0.0, initial_mm: 3.0}
  wind_speed_m_s: 0.0
  duration_s: 60.0
  settle_s: 1.0
  lead_in_s: 2.0
  hold_s: 0.5
  release_s: 0.04
