# rtahs campaign campaigns/flutter_bridge.yaml
# Flutter of three modes of a full bridge (beyond the thesis; issue 16, part 2), seen through a deck
# section at a third of the span: 1st vertical bending (0.6 Hz), 1st torsion (1.5 Hz) and 2nd
# vertical bending (1.1 Hz), 0.5 % damping each, their shapes at the section 0.866 (sin 60 deg and
# sin 120 deg). The section model follows the sum of the modes; the tunnel applies a flat plate's
# self-excited forces, and the modal p-k analysis puts flutter near 14.3 m/s, inside the tunnel's
# 23 m/s. Only the hybrid rig can be such a structure: springs are one 2-DOF section, not three
# modes of a bridge (rig.kind conventional is refused). Above flutter the safety layer trips.
name: flutter_bridge
description: Flutter of three bridge modes through a flat-plate section on the hybrid rig against the modal p-k analysis
seed: 2026
rig:
  tunnel:
    self_excited: {model: flat_plate}
    coefficients: {attack_angle_deg: [-6, 0, 6], cd: [0, 0, 0], cl: [0, 0, 0], cm: [0, 0, 0]}  # a flat plate at 0 deg: no static load
    viv: {enabled: false, shedding_lift_coefficient: 0.0}  # the vortex models are the B/D = 5 deck's
steps:
  - name: flutter_bridge
    procedure: bridge_flutter
    grid:
      product:
        wind_speed_m_s: [2.0, 4.0, 6.0, 8.0, 10.0, 11.0, 12.0, 13.0, 13.5, 14.0, 14.5, 15.0, 16.0, 17.0]
    acceptance:
      - {name: flutter_speed, metric: flutter_speed_m_s, table: flutter, against: flutter_speed_analytic_m_s, tolerance: 0.71,
         source: "modal p-k analysis with Theodorsen's function: within 5 % (14.3 m/s)"}
      # below flutter, every mode's identified damping within 0.2 points of the analysis at three speeds (damping_error_max_pct:
      # the largest of the run's modes); nearer flutter the hybrid loop's residual lag adds up to 0.4 points to the torsion mode
      - {name: damping_4_m_s, metric: damping_error_max_pct, where: {wind_speed_m_s: 4.0}, at_most: 0.2,
         source: "each mode's damping within 0.2 points of the modal p-k analysis"}
      - {name: damping_6_m_s, metric: damping_error_max_pct, where: {wind_speed_m_s: 6.0}, at_most: 0.2,
         source: "each mode's damping within 0.2 points of the modal p-k analysis"}
      - {name: damping_8_m_s, metric: damping_error_max_pct, where: {wind_speed_m_s: 8.0}, at_most: 0.2,
         source: "each mode's damping within 0.2 points of the modal p-k analysis"}
