# expect: steps.0.acceptance.1.name = 'g': duplicate gate name (gate 0 of this step has it)
# line: 9
name: bad
steps:
  - name: s
    procedure: fake
    acceptance:
      - {name: g, metric: value, at_most: 1.0}
      - {name: g, metric: value, at_least: 0.0}
