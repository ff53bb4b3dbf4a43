# rtahs campaign campaigns/force_balance.yaml
# Mean aerodynamic coefficients at -6...+6 deg (thesis section 3.2). The virtual tunnel carries
# the thesis's conventional coefficients (Table 3.3); the report sets both thesis tables beside ours.
name: force_balance
description: Force balance at attack angles -6 to +6 deg, 10 m/s (thesis Tables 3.2-3.3, Fig 3.9)
seed: 2021
steps:
  - name: force_balance
    procedure: force_balance
    grid:
      product:
        attack_angle_deg: [-6.0, -3.0, 0.0, 3.0, 6.0]
    acceptance:       # the balance recovers the coefficients the virtual tunnel carries (Table 3.3)
      - {name: cd, metric: cd, against: cd_configured, tolerance: 0.01, source: "Table 3.3 in the tunnel"}
      - {name: cl, metric: cl, against: cl_configured, tolerance: 0.01, source: "Table 3.3 in the tunnel"}
      - {name: cm, metric: cm, against: cm_configured, tolerance: 0.01, source: "Table 3.3 in the tunnel"}
reference:
  force_balance:
    rtahs:            # Table 3.2, measured by the RTAHS system
      attack_angle_deg: [-6, -3, 0, 3, 6]
      cd: [0.318357, 0.272683, 0.249168, 0.276278, 0.346219]
      cl: [-0.40858, -0.3353, -0.0341, 0.294265, 0.387224]
      cm: [0.021261, -0.00092, -0.00644, -0.00937, -0.03155]
    conventional:     # Table 3.3, measured by the conventional system
      attack_angle_deg: [-6, -3, 0, 3, 6]
      cd: [0.314069, 0.256529, 0.239039, 0.259385, 0.32225]
      cl: [-0.44341, -0.32893, -0.00181, 0.320959, 0.432646]
      cm: [0.048959, 0.031576, -0.0022, -0.03668, -0.05253]
