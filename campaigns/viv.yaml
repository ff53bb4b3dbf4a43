# rtahs campaign campaigns/viv.yaml
# Vortex-induced vibration of the B/D = 5 section (thesis section 4.2): for each damping of
# Table 4.2, a free-vibration pre-test identifies the damping (and so the Scruton number), then
# a wind-speed sweep from rest to 6 m/s gives the VA curve, on the conventional (springs) and on
# the hybrid rig, so that like is compared with like.
name: viv
description: VIV wind-speed sweep and VA curve, hybrid and conventional rigs (thesis Table 4.2, Figs 4.6-4.7)
seed: 2021
steps:
  - name: viv_pretest
    procedure: free_vibration
    params: {mass_kg: 15.0, frequency_hz: 3.0, initial_displacement_mm: 10.0, duration_s: 40.0, correct_sensor_skew: true}
    grid:
      product:
        rig.kind: [conventional, simulated]
        damping_pct: [1.2, 2.25, 3.75]
  - name: viv_sweep
    procedure: viv
    grid:
      product:
        rig.kind: [conventional, simulated]
        damping_pct: [1.2, 2.25, 3.75]
        wind_speed_m_s: [0.5, 1.0, 1.2, 1.3, 1.4, 1.5, 1.6, 1.7, 1.8, 1.9, 2.0, 2.1, 2.2, 2.3, 2.5, 3.0, 4.0, 5.0, 6.0]
    acceptance:       # "VIV has been observed at 1.5 m/s to 2.1 m/s", give or take the 0.1 m/s between speeds
      - {name: lock_in_lower, metric: lock_in_lower_m_s, table: va, within: [1.4, 2.2], source: "section 4.2.2: 1.5-2.1 m/s"}
      - {name: lock_in_upper, metric: lock_in_upper_m_s, table: va, within: [1.4, 2.2], source: "section 4.2.2: 1.5-2.1 m/s"}
reference:
  viv_sweep:
    scruton: {1.2pct: 68, 2.25pct: 128, 3.75pct: 214}   # Table 4.2
    lock_in_m_s: [1.5, 2.1]                               # "VIV has been observed at 1.5 m/s to 2.1 m/s"
