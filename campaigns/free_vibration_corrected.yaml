# rtahs campaign campaigns/free_vibration_corrected.yaml
# Beyond the thesis: its 108 free-vibration cases (campaigns/free_vibration.yaml) after a
# calibration. The calibration step moves the model without wind and identifies the load-cell /
# accelerometer skew and the moving mass M_E (docs/calibration.md); the 108 cases take both
# ({from: calibration.<metric>}): the controller aligns the two sensors by the identified skew
# before Eq. 2.2 and removes the identified M_E. The added damping of Table 4.1 (up to +0.16
# points at 15 kg) then vanishes: the gate holds every row's measured damping within 0.02 points of
# its target. Neither the controller nor the campaign is told the rig's sensor delays or its
# specimen mass: `--set rig.load_cell.delay_ms=3` or `--set rig.specimen.mass_kg=3.12` change what
# the calibration finds, and the cases follow. The report's Table 4.1 shows, per cell, ours
# (corrected) beside the thesis's (uncorrected) and the target (the row).
name: free_vibration_corrected
description: Calibration, then the 108-case free vibration with the skew and M_E it identified (Table 4.1 corrected)
seed: 2021
steps:
  - name: calibration
    procedure: sensor_calibration
  - name: free_vibration
    procedure: free_vibration
    controller:
      skew_correction: {enabled: true, skew_ms: {from: calibration.skew_ms}}
      experimental_mass_kg: {from: calibration.mass_kg}
    grid:
      product:
        mass_kg: [60.0, 30.0, 15.0]
        damping_pct: [0.2, 0.4, 0.6, 0.8]
      zip:                                  # 10 mm at 3 and 4 Hz, 5 mm at 5 Hz (section 4.1)
        frequency_hz: [3.0, 4.0, 5.0]
        initial_displacement_mm: [10.0, 10.0, 5.0]
    replicates: 3
    acceptance:
      - {name: damping, metric: damping_measured_pct, against: damping_target_pct, tolerance: 0.02, per: run,
         source: "issue 14: the skew and M_E corrected, every row within 0.02 points of its target"}
      - {name: frequency, metric: frequency_measured_hz, against: frequency_target_hz, tolerance: 0.02, per: group,
         source: "Table 4.1: f_m 3.00-3.01 Hz for f_t 3 Hz"}
reference:                                  # thesis Table 4.1 (means of three replicates), uncorrected
  free_vibration:
    damping_uncorrected_pct:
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
