# expect: steps.0.params.replicate = 1: is also varied by steps.0.replicates: set it in one place
# line: 8
name: bad
steps:
  - name: s
    procedure: fake
    params:
      replicate: 1
    replicates: 2
