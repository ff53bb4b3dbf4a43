# rtahs campaign campaigns/examples/identified_delay.yaml
# The delay identification's result seeds the compensator of the next step: on a rig whose motors
# are slower than the thesis's (a 20 ms transport delay), Improved AIC starts from the identified delay instead of
# the default alpha of 9 ticks (18 ms). alpha is in ticks and delay_ms in milliseconds: at the
# controller's 2 ms a tick, scale 0.5 converts one into the other. Measured: identified 23.9 ms,
# alpha 11.96 ticks, NRMS 0.54 %; the same sweep from the default alpha: 0.98 %.
name: identified_delay
description: The identified motor delay as the compensator's starting point (results passed between steps)
seed: 2021
rig:
  motor: {transport_delay_ms: 20.0}
steps:
  - name: identification
    procedure: delay_identification
  - name: sweep
    procedure: sine_sweep
    params: {compensation: improved_aic}
    controller:
      compensation: {alpha: {from: identification.delay_ms, scale: 0.5}}
    acceptance:
      - {name: nrms, metric: nrms_pct, at_most: 1.0, source: "Table 3.1's criterion for the compensated sweep, with margin"}
