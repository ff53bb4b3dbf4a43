# expect: --jobs 0: must be from 1 to 256 processes
# args: --jobs 0
# starts: --jobs 0:
name: bad
steps:
  - {name: s, procedure: fake}
