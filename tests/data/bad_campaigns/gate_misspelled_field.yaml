# expect: steps.0.acceptance.0.at_mots: unknown field; allowed: name, metric, table, where, at_most
# line: 8
name: bad
steps:
  - name: s
    procedure: fake
    acceptance:
      - {name: g, metric: value, at_mots: 1.0}
