# rtahs campaign campaigns/examples/motor_delay.yaml
# How much motor delay does Improved AIC absorb? A short sine sweep (1 and 2 Hz, 4 s each) with
# and without compensation, on motors whose transport delay is 10, 14 (the default) and 20 ms.
# Every table, figure legend and comparison of its report is split by the delay: none averages
# across it. The gates are the sine sweep's (Table 3.1, Fig 3.6): with 10 or 20 ms the
# uncompensated delay is no longer the thesis's ~18 ms, and that gate fails.
name: motor_delay
description: Short sine sweep with and without Improved AIC at three motor transport delays
seed: 2021
steps:
  - name: sweep
    procedure: sine_sweep
    params: {frequencies_hz: [1.0, 2.0], segment_s: 4.0, settle_s: 1.0}
    grid:
      product:
        rig.motor.transport_delay_ms: [10.0, 14.0, 20.0]
        compensation: [none, improved_aic]
    acceptance:
      - {name: delay_compensated, metric: max_abs_delay_ms, where: {compensation: improved_aic}, at_most: 1.0,
         source: "Fig 3.6 (a): within 1 ms"}
      - {name: delay_uncompensated, metric: max_abs_delay_ms, where: {compensation: none}, reference: 18.0, tolerance: 1.0,
         source: "Fig 3.6 (a): approximately 18 ms without compensation"}
reference:
  sweep:
    nrms_pct: {none: 31.16, improved_aic: 0.86}
    max_abs_delay_ms: {none: 18.0, improved_aic: 1.0}
    max_abs_magnitude_error: {improved_aic: 0.014}
