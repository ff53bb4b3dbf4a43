# expect: steps.0.name = 'ssssssssssssssssssssssssssssssssssssssssssssssssssssssss...: must be at most 64 characters long
# line: 5
name: bad
steps:
  - name: ssssssssssssssssssssssssssssssssssssssssssssssssssssssssssssssssssssssssssssssss
    procedure: fake
