# expect: steps.1.name = 's': duplicate step name (step 0 has it)
# line: 7
name: bad
steps:
  - name: s
    procedure: fake
  - name: s
    procedure: fake
