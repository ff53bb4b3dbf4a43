# expect: expected a mapping, got a list
# line: 3
- name: bad
