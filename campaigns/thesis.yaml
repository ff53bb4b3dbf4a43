# rtahs campaign campaigns/thesis.yaml   (make thesis)
# Every test of the thesis in its order: sections 3.1.1, 3.1.2, 3.2, 4.1 and 4.2. The steps,
# parameters and reference values are those of the five campaigns, included as they are.
name: thesis
description: All five tests of Shim (2021) in the thesis's order, ours beside the thesis's tables and figures
seed: 2021
include:
  - delay_identification.yaml
  - sine_sweep.yaml
  - force_balance.yaml
  - free_vibration.yaml
  - viv.yaml
