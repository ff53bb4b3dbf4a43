# expect: steps.0.params: the tag 'tag:yaml.org,2002:python/object/apply:os.system' is not allowed: a campaign holds plain mappings and lists
# line: 7
name: bad
steps:
  - name: s
    procedure: fake
    params: !!python/object/apply:os.system ["echo hi"]
