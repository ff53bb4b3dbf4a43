# expect: steps.1.replicates: expands to 6000 runs, 12000 with the steps before it
# line: 10
name: bad
steps:
  - name: s
    procedure: fake
    replicates: 6000
  - name: t
    procedure: fake
    replicates: 6000
