# expect: disturbance-list-for-number.yaml:6 disturbances.turbulence_sd_mps | got a list of 2
scenario: ../../mc-scenario.yaml
runs: 10
seed: 1
disturbances:
  turbulence_sd_mps: [1, 2]
