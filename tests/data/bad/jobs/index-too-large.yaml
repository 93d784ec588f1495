# expect: index-too-large.yaml:6 parameters[0].path | too large
campaign: ../../mc-campaign.yaml
training_runs: 4
validation_runs: 4
parameters:
  - {path: "schedule[123456789012345678901234567890].time_s", min: 1, max: 2}
