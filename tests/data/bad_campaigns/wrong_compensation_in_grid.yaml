# expect: steps.0.grid.product.controller.compensation.method.1 = 'fancy': must be one of 'none', 'inverse', 'aic', 'improved_aic', 'ats' or 'pi_lead'
# line: 9
name: bad
steps:
  - name: s
    procedure: fake
    grid:
      product:
        controller.compensation.method: [none, fancy]
