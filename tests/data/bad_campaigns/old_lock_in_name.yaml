# expect: renamed lock_in_m_s (a speed ends in _m_s, _ms is milliseconds)
# line: 10
# procedures: project
name: bad
steps:
  - name: viv_sweep
    procedure: viv
reference:
  viv_sweep:
    lock_in_ms: [1.5, 2.1]
