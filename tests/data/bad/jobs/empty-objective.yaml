# expect: empty-objective.yaml:7 objective | expected at least one term
campaign: ../../mc-campaign.yaml
training_runs: 4
validation_runs: 4
parameters:
  - {path: apf.k_a, min: 0.5, max: 2}
objective: {}
