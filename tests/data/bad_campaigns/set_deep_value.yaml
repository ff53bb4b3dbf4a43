# expect: steps.0.params.x: invalid YAML value: nested more than 20 levels deep
# args: --set 'steps.0.params.x=[[[[[[[[[[[[[[[[[[[[[[[[[]]]]]]]]]]]]]]]]]]]]]]]]]'
# starts: --set steps.0.params.x=[[[[[[[[[[[[[[[[[[[[[[[[[]]]]]]]]]]]]]]]]]]]]]]]]]:
name: bad
steps:
  - {name: s, procedure: fake}
