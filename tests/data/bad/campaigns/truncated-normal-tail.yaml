# expect: truncated-normal-tail.yaml:6 dispersions[0].min | holding at least 1e-9 of the probability
scenario: ../../mc-scenario.yaml
runs: 10
seed: 1
dispersions:
  - {path: leader.north_m, dist: truncated_normal, mean: 0, sd: 1, min: 40, max: 50}
