# expect: string-key-name.yaml:7 parameters[1].path | expected a numeric scenario key
campaign: ../../mc-campaign.yaml
training_runs: 4
validation_runs: 4
parameters:
  - {path: apf.k_a, min: 0.5, max: 2}
  - {path: name, min: 1, max: 2}
