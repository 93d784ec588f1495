# expect: bound-1e308.yaml:6 parameters[0].max | expected a number in [-1e+09, 1e+09]
campaign: ../../mc-campaign.yaml
training_runs: 4
validation_runs: 4
parameters:
  - {path: apf.k_a, min: 0.5, max: 1e308}
