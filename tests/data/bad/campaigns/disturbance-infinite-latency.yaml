# expect: disturbance-infinite-latency.yaml:7 disturbances.latency_s | expected a number in [0, 60]
scenario: ../../mc-scenario.yaml
runs: 10
seed: 1
disturbances:
  position_noise_m: 1.0
  latency_s: .inf
