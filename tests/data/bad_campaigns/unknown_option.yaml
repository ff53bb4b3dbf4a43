# expect: No such option: --job
# args: --job 2
# starts: root campaign:
name: bad
steps:
  - {name: s, procedure: fake}
