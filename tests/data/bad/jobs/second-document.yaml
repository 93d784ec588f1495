# expect: second-document.yaml:8 - | expected one YAML document
campaign: ../../mc-campaign.yaml
training_runs: 4
validation_runs: 4
parameters:
  - {path: apf.k_a, min: 0.5, max: 2}
---
validation_runs: 0
