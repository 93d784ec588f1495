# expect: validation-runs-zero.yaml:4 validation_runs | expected an integer in [1, 1000000]
campaign: ../../mc-campaign.yaml
training_runs: 4
validation_runs: 0
parameters:
  - {path: apf.k_a, min: 0.5, max: 2}
