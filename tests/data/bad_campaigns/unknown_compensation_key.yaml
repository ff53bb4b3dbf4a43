# expect: controller.compensation.alfa: unknown field; allowed: method, alpha, k_est
# line: 6
name: bad
controller:
  compensation:
    alfa: 9
steps:
  - {name: s, procedure: fake}
