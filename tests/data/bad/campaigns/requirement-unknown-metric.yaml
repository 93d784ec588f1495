# expect: requirement-unknown-metric.yaml:6 requirements[0].metric | expected a metric, an event class or a share of runs
scenario: ../../mc-scenario.yaml
runs: 10
seed: 1
requirements:
  - {metric: min_separaton_m, stat: p1, min: 5}
