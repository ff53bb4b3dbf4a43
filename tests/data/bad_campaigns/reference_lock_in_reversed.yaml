# expect: reference.viv_sweep.lock_in_m_s = [2.1, 1.5]: must be [lowest, highest] wind speed
# line: 10
# procedures: project
name: bad
steps:
  - name: viv_sweep
    procedure: viv
reference:
  viv_sweep:
    lock_in_m_s: [2.1, 1.5]
