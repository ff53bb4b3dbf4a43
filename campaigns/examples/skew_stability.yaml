# rtahs campaign campaigns/examples/skew_stability.yaml
# How much sensor skew does the hybrid loop take at low target mass? The thesis's free vibration
# at 15 kg, 3 Hz, 0.2 % (section 4.1), with the load cell's delay swept from 1 ms (no skew: the
# accelerometer's is 1 ms) to 4 ms (a 3 ms skew), no correction. Beyond the critical skew the loop
# oscillates at ~120 Hz (the residue of Eq. 2.2 times the compensator's high-frequency gain) until
# the accelerometer's range trips the run: its status is `failed`/tripped and `reason` says so.
# rtahs.analysis.hybrid_stability predicts the critical skew (docs/architecture.md, "Stability
# of the hybrid loop"); tests/analysis/test_hybrid_stability.py compares the two.
name: skew_stability
description: Free vibration at 15 kg, 3 Hz with the load cell's delay swept 1-4 ms (sensor skew 0-3 ms), uncorrected
seed: 2021
steps:
  - name: skew_sweep
    procedure: free_vibration
    params: {mass_kg: 15.0, frequency_hz: 3.0, damping_pct: 0.2, initial_displacement_mm: 10.0}
    grid:
      product:
        rig.load_cell.delay_ms: [1.0, 1.5, 2.0, 2.2, 2.3, 2.35, 2.4, 2.45, 2.5, 3.0, 4.0]
