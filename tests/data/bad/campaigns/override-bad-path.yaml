# expect: override-bad-path.yaml:6 overrides.apf..k_a | an empty key
scenario: ../../mc-scenario.yaml
runs: 10
seed: 1
overrides:
  apf..k_a: 2
