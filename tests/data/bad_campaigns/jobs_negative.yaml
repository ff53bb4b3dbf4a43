# expect: --jobs -1: must be from 1 to 256 processes
# args: --jobs -1
# starts: --jobs -1:
name: bad
steps:
  - {name: s, procedure: fake}
