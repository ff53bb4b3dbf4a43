# expect: stepz: unknown field; allowed: name, description, seed, rig, controller, reference, steps
# line: 4
name: bad
stepz:
  - {name: s, procedure: fake}
steps:
  - {name: s, procedure: fake}
