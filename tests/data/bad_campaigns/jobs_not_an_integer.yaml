# expect: Invalid value for '--jobs': Input should be a valid integer, unable to parse string as an integer
# args: --jobs abc
# starts: root campaign:
name: bad
steps:
  - {name: s, procedure: fake}
