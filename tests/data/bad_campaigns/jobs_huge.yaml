# expect: --jobs 100000000000000000000: must be from 1 to 256 processes
# args: --jobs 100000000000000000000
# starts: --jobs 100000000000000000000:
name: bad
steps:
  - {name: s, procedure: fake}
