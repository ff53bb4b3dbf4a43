# expect: steps.0.grid.product.rig.tunnel.attack_angle_deg.1 = 25.0: must be <= 20
# line: 9
name: bad
steps:
  - name: s
    procedure: fake
    grid:
      product:
        rig.tunnel.attack_angle_deg: [0.0, 25.0]
