# expect: steps.0.controller.compensation.method = 'smart': must be one of 'none', 'inverse', 'aic', 'improved_aic', 'ats' or 'pi_lead'
# line: 9
name: bad
steps:
  - name: s
    procedure: fake
    controller:
      compensation:
        method: smart
