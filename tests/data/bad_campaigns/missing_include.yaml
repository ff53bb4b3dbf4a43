# expect: include.0 = 'no_such_campaign.yaml': no such campaign file
# line: 5
name: bad
include:
  - no_such_campaign.yaml
