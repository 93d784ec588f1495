# expect: scenario-is-a-campaign.yaml:2 scenario | is a campaign file, not a scenario
scenario: sampled-value-refused.yaml
runs: 10
seed: 1
