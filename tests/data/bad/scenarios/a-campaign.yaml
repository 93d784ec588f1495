# expect: a-campaign.yaml:2 - | expected a scenario file, got a campaign file
scenario: ../../mc-scenario.yaml
runs: 10
seed: 1
