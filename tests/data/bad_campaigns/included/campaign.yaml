name: included
steps:
  - {name: a, procedure: fake}
