# rtahs campaign campaigns/examples/skew_stability.yaml
# How much sensor skew does the hybrid loop take at low target mass? The thesis's free vibration
# at 15 kg, 3 Hz, 0.2 % (section 4.1, 60 s), with the load cell's delay swept from 1 ms (no skew:
# the accelerometer's is 1 ms) to 4 ms (a 3 ms skew).
#   skew_sweep: no correction (the thesis's controller). Beyond the critical skew the loop
#     oscillates at ~131 Hz (Eq. 2.2's residue times the compensator's high-frequency gain) until
#     the accelerometer's range trips the run (status aborted, reason accelerometer_range).
#     Measured: load cell 2.25 ms runs, 2.3 ms trips: a critical skew of 1.25-1.3 ms;
#     rtahs.analysis.hybrid_stability predicts 1.27 ms (docs/architecture.md, "Stability of the
#     hybrid loop"); tests/control/test_skew_correction.py holds the two within 20 %.
#   robust: the same sweep with the robust option, a 60 Hz low-pass on the fed-back force
#     (controller.skew_correction.lowpass_hz), the skew itself left uncorrected: every run finishes
#     (predicted critical skew 5.5 ms), with Eq. 4.7's damping (damping_predicted_pct) as before.
name: skew_stability
description: Free vibration at 15 kg, 3 Hz with the load cell's delay swept 1-4 ms (skew 0-3 ms), without and with a 60 Hz force low-pass
seed: 2021
steps:
  - name: skew_sweep
    procedure: free_vibration
    params: {mass_kg: 15.0, frequency_hz: 3.0, damping_pct: 0.2, initial_displacement_mm: 10.0}
    grid:
      product:
        rig.load_cell.delay_ms: [1.0, 1.5, 2.0, 2.2, 2.25, 2.3, 2.4, 2.5, 3.0, 4.0]
  - name: robust
    procedure: free_vibration
    params: {mass_kg: 15.0, frequency_hz: 3.0, damping_pct: 0.2, initial_displacement_mm: 10.0}
    controller:
      skew_correction: {enabled: true, skew_ms: 0.0, lowpass_hz: 60.0}
    grid:
      product:
        rig.load_cell.delay_ms: [1.0, 1.5, 2.0, 2.2, 2.25, 2.3, 2.4, 2.5, 3.0, 4.0]
