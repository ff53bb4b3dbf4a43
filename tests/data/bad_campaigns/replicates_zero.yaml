# expect: steps.0.replicates = 0: must be >= 1
# line: 7
name: bad
steps:
  - name: s
    procedure: fake
    replicates: 0
