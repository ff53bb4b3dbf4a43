# rtahs campaign campaigns/examples/ats_sine_sweep.yaml
# The adaptive time-series compensator (ATS, Chae, Kazemibidokhti & Ricles 2013) beside Improved
# AIC on the thesis's sine sweep (section 3.1.2: 1-4 Hz, 10 mm, the simulated rig's ~18 ms
# delay). Both start from the thesis rig's 18 ms (alpha 9 ticks; a1 = 18 ms).
# The sweep's stiffness steps make the target's acceleration jump (the velocity is kept): ATS's
# second-order term a2 x_t'' turns that into a small step of the command. The second step holds
# a2 at 0 (first-order ATS), which is immune to it. Measured (docs/compensation.md): NRMS 0.345 %
# Improved AIC, 0.331 % ATS, 0.565 % first-order ATS.
name: ats_sine_sweep
description: ATS against Improved AIC on the thesis sine sweep (Table 3.1)
seed: 2021
steps:
  - name: sweep
    procedure: sine_sweep
    grid:
      product:
        compensation: [improved_aic, ats]
    acceptance:
      - {name: nrms_ats, metric: nrms_pct, where: {compensation: ats}, at_most: 0.86,
         source: "Table 3.1: 0.86 % with Improved AIC, the value to beat"}
  - name: sweep_first_order
    procedure: sine_sweep
    params: {compensation: ats}
    controller:
      compensation:
        ats: {a2_initial_s2: 0.0, a2_bounds_s2: [0.0, 0.0]}
    acceptance:
      - {name: nrms_ats, metric: nrms_pct, at_most: 0.86, source: "Table 3.1: 0.86 % with Improved AIC, the value to beat"}
reference:
  sweep:
    nrms_pct: {none: 31.16, improved_aic: 0.86}          # Table 3.1
