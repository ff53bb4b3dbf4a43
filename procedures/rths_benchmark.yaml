# The vRTHS benchmark (Silva, Dyke et al., MSSP 135 (2020) 106381; docs/rths_benchmark.md): a
# three-storey frame under a ground motion, its first storey on the benchmark's servo-hydraulic
# actuator (rig.kind: vrths, controller.dt_s: 1/4096 s), J1-J9 against the all-numerical frame.
procedure: rths_benchmark
description: vRTHS benchmark, one building case under one ground motion (J1-J9)
params:
  ground_motion: elcentro
  scale: 0.4
  building_case: 1
  compensation: pi_lead
