# rtahs campaign campaigns/examples/sensor_calibration.yaml
# Does the calibration find what the rig is? 30 s of random motion without wind (heave and
# pitch), on rigs whose load cell lags the accelerometer by 0 to 3 ms and whose specimen is 10 %
# lighter, as built, or 10 % heavier. Each run's identified skew and mass are held to the rig's
# configuration (which the identification never reads: it is set beside it, as the force
# balance sets the configured coefficients). docs/calibration.md explains the method.
name: sensor_calibration
description: Sensor skew and moving mass identified on rigs of four skews and three specimen masses
seed: 2021
steps:
  - name: calibration
    procedure: sensor_calibration
    grid:
      product:
        rig.load_cell.delay_ms: [1.0, 2.0, 3.0, 4.0]      # skews 0 to 3 ms (accelerometer 1 ms)
        rig.specimen.mass_kg: [2.6766, 2.974, 3.2714]     # -10 %, as built, +10 %
    acceptance:
      - {name: skew, metric: skew_ms, against: skew_configured_ms, tolerance: 0.05,
         source: "issue 14: the skew within 0.05 ms"}
      - {name: mass, metric: mass_kg, against: mass_configured_kg, tolerance: 0.0134,
         source: "issue 14: M_E within 0.5 % (of the lightest, 2.68 kg)"}
