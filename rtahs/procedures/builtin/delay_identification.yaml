# Thesis section 3.1.1: random signal of 1 mm peak over 0.1-10 Hz, 60 s at 500 Hz, no
# compensation; Bode plot by the H1 estimator and the delay from the phase slope (Eq. 3.1).
procedure: delay_identification
description: Random-signal delay identification (thesis 3.1.1, Figs 3.1-3.2, Eq. 3.1)
params:
  duration_s: 60.0
  f_min_hz: 0.1
  f_max_hz: 10.0
  peak_amplitude_mm: 1.0
  taper_s: 1.0
  signal_seed: 1
  dof: heave
  compensation: none
  segment_ticks: 4096
  min_coherence: 0.9
