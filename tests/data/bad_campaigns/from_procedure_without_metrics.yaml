# expect: steps.1.params.duration_s.from = 'free.damping_measured_pct': procedure kind 'free_vibration' (step 'free') has no metric 'damping_measured_pct'; allowed: none: it gives no metric to later steps
# line: 11
# procedures: project
name: bad
steps:
  - name: free
    procedure: free_vibration
  - name: delay
    procedure: delay_identification
    params:
      duration_s: {from: free.damping_measured_pct}
