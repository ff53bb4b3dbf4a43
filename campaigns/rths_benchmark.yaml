# rtahs campaign campaigns/rths_benchmark.yaml   (docs/rths_benchmark.md)
# The vRTHS benchmark of Silva, Dyke et al., MSSP 135 (2020) 106381: a three-storey frame under
# El Centro x 0.4, its first storey on the benchmark's servo-hydraulic actuator (rig.kind: vrths,
# the nominal plant) at 4096 Hz. The benchmark's sample controller (pi_lead) reproduces the
# paper's Table 3 for the four building cases; rtahs's own compensators follow on the same plant.
# ATS (Chae et al. 2013) runs with its defaults. The Monte-Carlo steps draw 20 perturbed plants
# (the benchmark's normal distributions of a3, b1, b2 and k_e; the same 20 for every controller
# and case: one seed) for the sample controller, the inverse and ATS.
# inverse, aic and improved_aic start from alpha = 108.34 ticks and k = 0.938: the values that
# make the compensated nominal plant k (alpha z - alpha + 1) Gp(z) exactly 1 at the first mode of
# building case 1 (3.61 Hz; docs/rths_benchmark.md).
name: rths_benchmark
description: The vRTHS benchmark (Silva, Dyke et al. 2020), the sample controller against Table 3 and rtahs's compensators
seed: 2020
rig:
  kind: vrths
controller:
  dt_s: 0.000244140625  # 1/4096 s, the benchmark's sample rate
steps:
  - name: sample_controller
    procedure: rths_benchmark
    params: {ground_motion: elcentro, scale: 0.4, compensation: pi_lead}
    grid:
      product:
        building_case: [1, 2, 3, 4]
    acceptance:
      - {name: j1_table_3, metric: J1_mean, table: statistics, against: J1_paper, tolerance: 0.2, source: "Silva, Dyke et al. (2020) Table 3"}
      - {name: j2_table_3, metric: J2_mean, table: statistics, against: J2_paper, tolerance: 0.5, source: "Silva, Dyke et al. (2020) Table 3"}
      - {name: j3_table_3, metric: J3_mean, table: statistics, against: J3_paper, tolerance: 0.5, source: "Silva, Dyke et al. (2020) Table 3"}
      - {name: j4_table_3, metric: J4_mean, table: statistics, against: J4_paper, tolerance: 0.5, source: "Silva, Dyke et al. (2020) Table 3"}
      - {name: j5_table_3, metric: J5_mean, table: statistics, against: J5_paper, tolerance: 0.5, source: "Silva, Dyke et al. (2020) Table 3"}
      - {name: j6_table_3, metric: J6_mean, table: statistics, against: J6_paper, tolerance: 0.5, source: "Silva, Dyke et al. (2020) Table 3"}
      - {name: j7_table_3, metric: J7_mean, table: statistics, against: J7_paper, tolerance: 0.5, source: "Silva, Dyke et al. (2020) Table 3"}
      - {name: j8_table_3, metric: J8_mean, table: statistics, against: J8_paper, tolerance: 0.5, source: "Silva, Dyke et al. (2020) Table 3"}
      - {name: j9_table_3, metric: J9_mean, table: statistics, against: J9_paper, tolerance: 0.5, source: "Silva, Dyke et al. (2020) Table 3"}
  - name: inverse
    procedure: rths_benchmark
    params: {ground_motion: elcentro, scale: 0.4, compensation: inverse}
    controller: {compensation: {alpha: 108.34, k_est: 0.938}}
    grid:
      product:
        building_case: [1, 2, 3, 4]
    acceptance:
      - {name: j2_case_1, metric: J2_mean, table: statistics, where: {building_case: 1}, at_most: 5.0, source: "issue 15: sample controller 10.4"}
      - {name: j4_case_1, metric: J4_mean, table: statistics, where: {building_case: 1}, at_most: 15.0, source: "issue 15: sample controller 36.1"}
  - name: aic
    procedure: rths_benchmark
    params: {ground_motion: elcentro, scale: 0.4, compensation: aic}
    controller: {compensation: {alpha: 108.34, k_est: 0.938}}
    grid:
      product:
        building_case: [1, 2, 3, 4]
  - name: improved_aic
    procedure: rths_benchmark
    params: {ground_motion: elcentro, scale: 0.4, compensation: improved_aic}
    controller: {compensation: {alpha: 108.34, k_est: 0.938}}
    grid:
      product:
        building_case: [1, 2, 3, 4]
  - name: ats
    procedure: rths_benchmark
    params: {ground_motion: elcentro, scale: 0.4, compensation: ats}
    grid:
      product:
        building_case: [1, 2, 3, 4]
  - name: sample_controller_uncertain
    procedure: rths_benchmark
    params: {ground_motion: elcentro, scale: 0.4, compensation: pi_lead}
    grid:
      product:
        building_case: [1, 2, 3, 4]
      random:
        rig.vrths.a3: {normal: [3.3, 1.3]}
        rig.vrths.b1: {normal: [425.0, 3.3]}
        rig.vrths.b2: {normal: [9.9976e4, 3.3e3]}
        rig.vrths.specimen_stiffness_n_per_m: {normal: [1.19e6, 5.0e4]}
        n: 20
        seed: 2020
  - name: inverse_uncertain
    procedure: rths_benchmark
    params: {ground_motion: elcentro, scale: 0.4, compensation: inverse}
    controller: {compensation: {alpha: 108.34, k_est: 0.938}}
    grid:
      product:
        building_case: [1, 2, 3, 4]
      random:
        rig.vrths.a3: {normal: [3.3, 1.3]}
        rig.vrths.b1: {normal: [425.0, 3.3]}
        rig.vrths.b2: {normal: [9.9976e4, 3.3e3]}
        rig.vrths.specimen_stiffness_n_per_m: {normal: [1.19e6, 5.0e4]}
        n: 20
        seed: 2020
  - name: ats_uncertain
    procedure: rths_benchmark
    params: {ground_motion: elcentro, scale: 0.4, compensation: ats}
    grid:
      product:
        building_case: [1, 2, 3, 4]
      random:
        rig.vrths.a3: {normal: [3.3, 1.3]}
        rig.vrths.b1: {normal: [425.0, 3.3]}
        rig.vrths.b2: {normal: [9.9976e4, 3.3e3]}
        rig.vrths.specimen_stiffness_n_per_m: {normal: [1.19e6, 5.0e4]}
        n: 20
        seed: 2020
