# expect: campaign-is-a-scenario.yaml:2 campaign | is a scenario file, not a campaign
campaign: ../../mc-scenario.yaml
training_runs: 4
validation_runs: 4
parameters:
  - {path: apf.k_a, min: 0.5, max: 2}
