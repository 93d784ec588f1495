# expect: override-refused.yaml:6 overrides.apf.k_a | apf.k_a: expected a positive number
scenario: ../../mc-scenario.yaml
runs: 10
seed: 1
overrides:
  apf.k_a: -2
