# expect: name: required field missing
# line: 3
description: no name
steps:
  - {name: s, procedure: fake}
