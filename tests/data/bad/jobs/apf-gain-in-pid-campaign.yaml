# expect: apf-gain-in-pid-campaign.yaml:6 parameters[0].path | not used by formation_law: pid
campaign: ../../../../configs/campaigns/pid-formation-1k.yaml
training_runs: 4
validation_runs: 4
parameters:
  - {path: apf.k_a, min: 0.5, max: 2}
