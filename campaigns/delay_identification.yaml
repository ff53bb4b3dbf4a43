# rtahs campaign campaigns/delay_identification.yaml
# The rig's delay, identified from a random signal (thesis section 3.1.1).
name: delay_identification
description: Random-signal identification of the motors' delay and magnitude (thesis Figs 3.1-3.2, Eq. 3.1)
seed: 2021
steps:
  - name: identification
    procedure: delay_identification
    acceptance:              # the rig's delay as the thesis identified it (Eq. 3.1, "approximately 18 ms")
      - {name: delay, metric: delay_ms, reference: 18.27, tolerance: 1.0, source: "Eq. 3.1"}
      - {name: magnitude, metric: magnitude_mean, reference: 1.0, tolerance: 0.05, source: "Fig 3.2: almost 1"}
reference:
  identification:
    delay_ms: 18.27          # Eq. 3.1: phase = -6.578 f deg
    phase_slope_deg_per_hz: -6.578
    magnitude_mean: 1.0      # "the amplitude ratio is almost 1"
