# expect: invalid YAML: found character '\t' that cannot start any token
# line: 5
name: bad
steps:
	- name: s
