# rtahs campaign campaigns/sine_sweep.yaml
# Improved AIC against no compensation on the thesis's sine sweep (section 3.1.2).
name: sine_sweep
description: Sine sweep 1-4 Hz, 10 mm, without and with Improved AIC (thesis Table 3.1, Figs 3.4-3.6)
seed: 2021
steps:
  - name: sweep
    procedure: sine_sweep
    grid:
      product:
        compensation: [none, improved_aic]
    acceptance:
      - {name: nrms_compensated, metric: nrms_pct, where: {compensation: improved_aic}, at_most: 0.86,
         source: "Table 3.1: 0.86 % with Improved AIC"}
      - {name: delay_compensated, metric: max_abs_delay_ms, where: {compensation: improved_aic}, at_most: 1.0,
         source: "Fig 3.6 (a): within 1 ms"}
      - {name: magnitude_compensated, metric: max_abs_magnitude_error, where: {compensation: improved_aic}, at_most: 0.014,
         source: "Fig 3.6 (b): error below 1.4 %"}
      - {name: delay_uncompensated, metric: max_abs_delay_ms, where: {compensation: none}, reference: 18.0, tolerance: 1.0,
         source: "Fig 3.6 (a): approximately 18 ms without compensation"}
reference:                   # the thesis's values, shown beside ours in the report
  sweep:
    nrms_pct: {none: 31.16, improved_aic: 0.86}          # Table 3.1
    max_abs_delay_ms: {none: 18.0, improved_aic: 1.0}    # Fig 3.6 (a): ~18 ms, within 1 ms
    max_abs_magnitude_error: {improved_aic: 0.014}       # Fig 3.6 (b): error below 1.4 %
