# rtahs campaign campaigns/free_vibration.yaml  (the README's main job)
# The 108-case free-vibration test of the thesis, section 4.1: 3 masses x 4 damping ratios x
# 3 frequencies x 3 replicates, force feedback with inertial-force removal, Improved AIC, no wind.
name: free_vibration
description: 108-case free vibration with force feedback (thesis Table 4.1, Figs 4.2-4.4)
seed: 2021
steps:
  - name: free_vibration
    procedure: free_vibration
    grid:
      product:
        mass_kg: [60.0, 30.0, 15.0]
        damping_pct: [0.2, 0.4, 0.6, 0.8]
      zip:                                  # 10 mm at 3 and 4 Hz, 5 mm at 5 Hz (section 4.1)
        frequency_hz: [3.0, 4.0, 5.0]
        initial_displacement_mm: [10.0, 10.0, 5.0]
    replicates: 3
    acceptance:                             # Table 4.1 and Eq. 4.7, means of the replicates
      - {name: frequency, metric: frequency_measured_hz, against: frequency_target_hz, tolerance: 0.02, per: group,
         source: "Table 4.1: f_m 3.00-3.01 Hz for f_t 3 Hz"}
      - {name: damping, metric: damping_measured_pct, against: damping_predicted_pct, tolerance: 0.03, per: group,
         source: "Eq. 4.7, Fig 4.4: apparent damping as the sensor delays predict"}
reference:                                  # thesis Table 4.1 (means of three replicates)
  free_vibration:
    damping_measured_pct:
      3Hz_0.2pct_60kg: 0.25
      3Hz_0.2pct_30kg: 0.28
      3Hz_0.2pct_15kg: 0.36
      3Hz_0.4pct_60kg: 0.45
      3Hz_0.4pct_30kg: 0.49
      3Hz_0.4pct_15kg: 0.56
      3Hz_0.6pct_60kg: 0.65
      3Hz_0.6pct_30kg: 0.69
      3Hz_0.6pct_15kg: 0.8
      3Hz_0.8pct_60kg: 0.85
      3Hz_0.8pct_30kg: 0.89
      3Hz_0.8pct_15kg: 0.96
      4Hz_0.2pct_60kg: 0.21
      4Hz_0.2pct_30kg: 0.2
      4Hz_0.2pct_15kg: 0.21
      4Hz_0.4pct_60kg: 0.41
      4Hz_0.4pct_30kg: 0.41
      4Hz_0.4pct_15kg: 0.4
      4Hz_0.6pct_60kg: 0.61
      4Hz_0.6pct_30kg: 0.61
      4Hz_0.6pct_15kg: 0.61
      4Hz_0.8pct_60kg: 0.81
      4Hz_0.8pct_30kg: 0.81
      4Hz_0.8pct_15kg: 0.81
      5Hz_0.2pct_60kg: 0.22
      5Hz_0.2pct_30kg: 0.24
      5Hz_0.2pct_15kg: 0.29
      5Hz_0.4pct_60kg: 0.42
      5Hz_0.4pct_30kg: 0.44
      5Hz_0.4pct_15kg: 0.49
      5Hz_0.6pct_60kg: 0.63
      5Hz_0.6pct_30kg: 0.65
      5Hz_0.6pct_15kg: 0.69
      5Hz_0.8pct_60kg: 0.84
      5Hz_0.8pct_30kg: 0.86
      5Hz_0.8pct_15kg: 0.88
    frequency_measured_hz:
      3Hz_60kg: 3.0
      3Hz_30kg: 3.0
      3Hz_15kg: 3.01
      4Hz_60kg: 4.0
      4Hz_30kg: 4.0
      4Hz_15kg: 4.01
      5Hz_60kg: 5.0
      5Hz_30kg: 5.0
      5Hz_15kg: 5.0
