# expect: steps.0.procedure = 'no_such_procedure': no
# line: 6
name: bad
steps:
  - name: s
    procedure: no_such_procedure
