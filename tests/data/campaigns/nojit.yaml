# Short runs through every compiled kernel, for tests/test_nojit.py and for stepping a tick in a
# debugger (docs/architecture.md, "Debugging the kernels"):
#   NUMBA_DISABLE_JIT=1 rtahs campaign tests/data/campaigns/nojit.yaml --out /tmp/nojit
# calm: the hybrid loop (Eq. 2.2 force feedback, CDM Eq. 2.5, Improved AIC) on the simulated rig;
# windy: the tunnel's buffeting, shedding and self-excited (VIV) lift, on the simulated and the
# conventional rig; faults: a motor force limit (the sub-stepped servo), then a NaN load cell that
# trips the safety layer and ramps the command to rest.
name: nojit
description: Short runs through every compiled kernel, compiled and as plain Python (NUMBA_DISABLE_JIT=1)
seed: 2021
steps:
  - name: calm
    procedure: free_vibration
    params: {mass_kg: 60.0, frequency_hz: 5.0, damping_pct: 0.8, initial_displacement_mm: 5.0, duration_s: 8.0}
  - name: windy
    procedure: free_vibration
    params: {mass_kg: 15.0, frequency_hz: 3.0, damping_pct: 3.75, initial_displacement_mm: 10.0, duration_s: 6.0}
    rig: {tunnel: {wind_speed_m_s: 1.0}}
    grid: {product: {rig.kind: [conventional, simulated]}}
  - name: faults
    procedure: free_vibration
    params: {mass_kg: 60.0, frequency_hz: 5.0, damping_pct: 0.8, initial_displacement_mm: 5.0, duration_s: 5.0}
    rig:
      faults:
        - {kind: motor_saturation, at_s: 3.0, duration_s: 0.3, magnitude: 100.0}
        - {kind: sensor_dropout, channel: force_lift_n, at_s: 4.0, duration_s: 0.1}
