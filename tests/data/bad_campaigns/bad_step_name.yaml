# expect: steps.0.name = 'Step One': must match ^[a-z0-9_]+$
# line: 5
name: bad
steps:
  - name: Step One
    procedure: fake
