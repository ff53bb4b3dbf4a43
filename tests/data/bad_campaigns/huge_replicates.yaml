# expect: steps.0.replicates: expands to 1000000 runs; a campaign may have at most 10000 runs
# line: 7
name: bad
steps:
  - name: s
    procedure: fake
    replicates: 1000000
