# expect: steps.1.controller.skew_correction.skew_ms.from = 'calibration.skew_s': procedure kind 'sensor_calibration' (step 'calibration') has no metric 'skew_s'; allowed: one of skew_ms,
# line: 12
# procedures: project
name: bad
steps:
  - name: calibration
    procedure: sensor_calibration
  - name: cases
    procedure: delay_identification
    controller:
      skew_correction:
        skew_ms: {from: calibration.skew_s}
