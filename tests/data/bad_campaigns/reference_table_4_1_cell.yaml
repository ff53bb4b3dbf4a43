# expect: reference.free_vibration.damping_measured_pct.3Hz_0.2pct_60.0kg = '3Hz_0.2pct_60.0kg': a condition like 3Hz_0.2pct_60kg
# line: 11
# procedures: project
name: bad
steps:
  - name: free_vibration
    procedure: free_vibration
reference:
  free_vibration:
    damping_measured_pct:
      3Hz_0.2pct_60.0kg: 0.25
