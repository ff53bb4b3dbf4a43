# expect: controller.compensation.method = 'none': is ignored: free_vibration sets it from params.compensation (here improved_aic); set that instead
# line: 7
# procedures: project
name: bad
controller:
  compensation:
    method: none
steps:
  - name: free
    procedure: free_vibration
