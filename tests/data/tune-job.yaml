# A small tuning job for the tests: two gains of the runner-test campaign, six training and
# six validation runs, started from a deliberately weak lateral gain.
name: tune-test
campaign: mc-campaign.yaml
training_runs: 6
validation_runs: 6
parameters:
  - {path: apf.control.lateral.kp, min: 0.5, max: 8, initial: 0.5}
  - {path: apf.follower.k_r1, min: 2000, max: 200000, scale: log}
objective:
  separation: {below_m: 15, weight: 1}
  formation_error: {weight: 0.1}
  time_to_formation: {weight: 0.02, not_reached_s: 30}
optimizer: {method: bobyqa, max_evaluations: 30}
