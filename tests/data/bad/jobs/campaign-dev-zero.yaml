# expect: campaign-dev-zero.yaml:2 campaign | expected a regular file
campaign: /dev/zero
training_runs: 4
validation_runs: 4
parameters:
  - {path: apf.k_a, min: 0.5, max: 2}
