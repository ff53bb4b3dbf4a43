# expect: steps.0.replicates = 1.5: expected an integer, got a number
# line: 7
name: bad
steps:
  - name: s
    procedure: fake
    replicates: 1.5
