# expect: include.1 = 'included/campaign.yaml': is already included (include.0)
# line: 6
name: bad
include:
  - included/campaign.yaml
  - included/campaign.yaml
