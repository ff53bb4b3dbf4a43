# expect: expected a mapping, got a list
# line: 1
- name: bad
