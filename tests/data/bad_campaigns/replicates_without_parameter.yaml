# expect: steps.0.replicates = 3: procedure kind 'plain' has no 'replicate' parameter; must be 1
# line: 7
name: bad
steps:
  - name: s
    procedure: plain
    replicates: 3
