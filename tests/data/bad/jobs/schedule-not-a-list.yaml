# expect: schedule-not-a-list.yaml:6 parameters[0].path | expected a list (the schedule generator appends to it)
campaign: ../../mc-campaign.yaml
training_runs: 3
validation_runs: 4
parameters:
  - {path: "schedule", min: 1, max: 2}
