# expect: sampled-value-refused.yaml:7 dispersions[1].path | spacing_m: expected a number in (0, 100000]
scenario: ../../mc-scenario.yaml
runs: 10
seed: 1
dispersions:
  - {path: apf.k_a, dist: uniform, min: 0.5, max: 1}
  - {path: spacing_m, dist: uniform, min: -50, max: -40}
