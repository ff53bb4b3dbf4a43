# rtahs campaign campaigns/flutter.yaml
# Flutter of a flat-plate section (beyond the thesis): 30 kg and 0.3 kg m^2 on the 0.75 m span,
# heave 0.75 Hz and pitch 1.5 Hz, so that a flat plate's classical flutter comes at about 16 m/s,
# inside the tunnel's 23 m/s (mass and frequencies are numbers on the hybrid rig). Each wind
# speed is a coupled free vibration on the conventional rig (springs) and on the hybrid rig; the
# tunnel applies Theodorsen's self-excited forces. Above the flutter speed the response grows
# until the hybrid's safety layer trips or the conventional rig's catch takes the model.
name: flutter
description: Flutter speed of a flat-plate section on both rigs against the p-k analysis
seed: 2026
rig:
  tunnel:
    self_excited: {model: flat_plate}
    coefficients: {attack_angle_deg: [-6, 0, 6], cd: [0, 0, 0], cl: [0, 0, 0], cm: [0, 0, 0]}  # a flat plate at 0 deg: no static load
    viv: {enabled: false, shedding_lift_coefficient: 0.0}  # the vortex models are the B/D = 5 deck's
steps:
  - name: flutter
    procedure: flutter
    grid:
      product:
        rig.kind: [conventional, simulated]
        wind_speed_m_s: [2.0, 4.0, 6.0, 8.0, 10.0, 12.0, 13.0, 14.0, 15.0, 15.5, 16.0, 16.5, 17.0, 18.0]
    acceptance:
      - {name: flutter_speed, metric: flutter_speed_m_s, table: flutter, against: flutter_speed_analytic_m_s, tolerance: 0.48,
         where: {rig: conventional}, source: "p-k analysis with Theodorsen's function: within 3 % (16.1 m/s)"}
      - {name: flutter_speed_hybrid, metric: flutter_speed_m_s, table: flutter, against: flutter_speed_analytic_m_s, tolerance: 0.8,
         where: {rig: hybrid}, source: "within 5 % of the analytic flutter speed, as of the conventional rig's"}
