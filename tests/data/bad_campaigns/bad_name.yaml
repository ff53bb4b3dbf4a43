# expect: name = 'Bad Name': must match ^[a-z0-9_-]+$
# line: 3
name: Bad Name
steps:
  - {name: s, procedure: fake}
