# expect: max-time-tiny.yaml:7 optimizer.max_time_s | expected a number in [1, 1e+07]
campaign: ../../mc-campaign.yaml
training_runs: 4
validation_runs: 4
parameters:
  - {path: apf.k_a, min: 0.5, max: 2}
optimizer: {method: bobyqa, max_time_s: 1e-9}
