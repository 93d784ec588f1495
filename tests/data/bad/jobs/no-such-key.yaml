# expect: no-such-key.yaml:6 parameters[0].path | unknown key
campaign: ../../mc-campaign.yaml
training_runs: 4
validation_runs: 4
parameters:
  - {path: apf.k_b, min: 0.5, max: 2}
