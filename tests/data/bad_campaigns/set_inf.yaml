# expect: controller.dt_s = inf: must be a finite number
# args: --set controller.dt_s=.inf
# starts: --set controller.dt_s=.inf:
name: bad
steps:
  - {name: s, procedure: fake}
