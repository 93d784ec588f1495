# expect: stray-comma.yaml:2 - | not valid YAML: more than 200000 nodes
, campaign: ../../mc-campaign.yaml
