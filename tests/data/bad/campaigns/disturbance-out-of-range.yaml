# expect: disturbance-out-of-range.yaml:6 disturbances.dropout_probability | expected a number in [0, 1], got '1.5'
scenario: ../../mc-scenario.yaml
runs: 10
seed: 1
disturbances:
  dropout_probability: 1.5
