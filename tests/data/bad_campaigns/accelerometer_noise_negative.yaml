# expect: rig.accelerometer.noise_ms2 = -0.1: must be >= 0; allowed: [0, 100] m/s^2
# line: 6
name: bad
rig:
  accelerometer:
    noise_ms2: -0.1
steps:
  - {name: s, procedure: fake}
