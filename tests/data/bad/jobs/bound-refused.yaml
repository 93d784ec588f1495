# expect: bound-refused.yaml:6 parameters[0].path | makes run 0's scenario invalid
campaign: ../../mc-campaign.yaml
training_runs: 4
validation_runs: 4
parameters:
  - {path: apf.k_a, min: -1, max: 2}
