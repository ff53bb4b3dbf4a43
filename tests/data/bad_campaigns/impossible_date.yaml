# expect: description: cannot read this value: month must be in 1..12
# line: 4
name: bad
description: 2021-13-45
steps:
  - {name: s, procedure: fake}
