# rtahs campaign campaigns/buffeting.yaml
# Buffeting of the flutter campaign's flat-plate section (30 kg, 0.3 kg m^2, heave 0.75 Hz, pitch
# 1.5 Hz) by vertical turbulence: von Karman's spectrum, I_w = 1 %, L_w = 0.2 m, through Sears's
# admittance, with Theodorsen's self-excited forces acting on the motion. At 10 and 13 m/s (below
# the flutter speed, 16.1 m/s) on both rigs, 2400 s records: the RMS heave and pitch against the
# frequency-domain prediction (within 10 %), each with its own statistical uncertainty (under 3 %).
# The second step repeats a shorter record over 20 seeds to check that uncertainty's formula.
name: buffeting
description: RMS buffeting response of a flat-plate section on both rigs against the frequency-domain prediction
seed: 2026
rig:
  tunnel:
    self_excited: {model: flat_plate}
    vertical_turbulence: {intensity: 0.01, length_scale_m: 0.2}
    turbulence_intensity: 0.0  # the along-wind gust's quasi-steady load is the B/D = 5 deck's, and zero on a flat plate
    coefficients: {attack_angle_deg: [-6, 0, 6], cd: [0, 0, 0], cl: [0, 0, 0], cm: [0, 0, 0]}  # a flat plate at 0 deg: no static load
    viv: {enabled: false, shedding_lift_coefficient: 0.0}  # the vortex models are the B/D = 5 deck's
steps:
  - name: buffeting
    procedure: buffeting
    grid:
      product:
        rig.kind: [conventional, simulated]
        wind_speed_m_s: [10.0, 13.0]
    acceptance:
      - {name: rms_heave, metric: rms_heave_ratio, reference: 1.0, tolerance: 0.1,
         source: "frequency-domain prediction (Theodorsen, Sears, von Karman): within 10 %"}
      - {name: rms_pitch, metric: rms_pitch_ratio, reference: 1.0, tolerance: 0.1,
         source: "frequency-domain prediction (Theodorsen, Sears, von Karman): within 10 %"}
      - {name: heave_uncertainty, metric: rms_heave_uncertainty_pct, at_most: 3.0, source: "the RMS estimate's own uncertainty under 3 %"}
      - {name: pitch_uncertainty, metric: rms_pitch_uncertainty_pct, at_most: 3.0, source: "the RMS estimate's own uncertainty under 3 %"}
  - name: seeds
    procedure: buffeting
    replicates: 20
    params: {duration_s: 300.0}
    grid:
      product:
        rig.kind: [conventional]
        wind_speed_m_s: [10.0]
    acceptance:
      - {name: heave_scatter, metric: rms_heave_scatter_z, table: seeds, within: [-3.0, 3.0],
         source: "scatter over 20 seeds against the formula's uncertainty: within 3 standard errors"}
      - {name: pitch_scatter, metric: rms_pitch_scatter_z, table: seeds, within: [-3.0, 3.0],
         source: "scatter over 20 seeds against the formula's uncertainty: within 3 standard errors"}
