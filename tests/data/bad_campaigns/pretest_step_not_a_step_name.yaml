# expect: steps.0.params.pretest_step = 'Pre Test': must match
# line: 9
# procedures: project
name: bad
steps:
  - name: s
    procedure: viv
    params:
      pretest_step: Pre Test
