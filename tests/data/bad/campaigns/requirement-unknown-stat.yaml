# expect: requirement-unknown-stat.yaml:6 requirements[0].stat | expected a statistic of a metric (mean, mean_lower95
scenario: ../../mc-scenario.yaml
runs: 10
seed: 1
requirements:
  - {metric: min_separation_m, stat: p55, min: 5}
