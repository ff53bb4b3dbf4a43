# Beyond the thesis (its section 4.1's open problem): the model moved without wind by band-limited
# random targets in heave and pitch, 0.5 mm peak at the supports over 2-20 Hz, 30 s, no
# compensation. The phase of the load cells' force against the accelerometer gives their skew
# (Eq. 4.7), its magnitude the moving mass M_E of Eq. 2.2 (and I_E in pitch).
procedure: sensor_calibration
description: Sensor skew and moving mass without wind (Eq. 2.2, Eq. 4.7)
params:
  duration_s: 30.0
  f_min_hz: 2.0
  f_max_hz: 20.0
  peak_amplitude_mm: 0.5
  taper_s: 1.0
  signal_seed: 1
  compensation: none
  segment_ticks: 2048
  min_coherence: 0.9
