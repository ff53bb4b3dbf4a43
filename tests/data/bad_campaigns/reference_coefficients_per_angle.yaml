# expect: reference.force_balance.rtahs.cd = [0.3, 0.2]: has 2 values for 3 attack angles
# line: 12
# procedures: project
name: bad
steps:
  - name: force_balance
    procedure: force_balance
reference:
  force_balance:
    rtahs:
      attack_angle_deg: [-3, 0, 3]
      cd: [0.3, 0.2]
