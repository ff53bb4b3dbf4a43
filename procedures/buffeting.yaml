# Beyond the thesis: buffeting of a heave-pitch section by vertical turbulence (its recommendations
# for further study name multi-mode buffeting). One run per wind speed: the model at rest, let go in
# turbulent wind; the RMS heave and pitch against the frequency-domain prediction. The default
# target is the flutter procedure's (a flat plate's flutter near 16 m/s).
procedure: buffeting
description: Buffeting of a heave-pitch section by vertical turbulence (RMS response against the frequency domain)
params:
  mass_kg: 30.0
  inertia_kgm2: 0.3
  frequency_heave_hz: 0.75
  frequency_pitch_hz: 1.5
  damping_heave_pct: 0.5
  damping_pitch_pct: 0.5
  wind_speed_m_s: 10.0
  duration_s: 2400.0
  transient_s: 30.0
