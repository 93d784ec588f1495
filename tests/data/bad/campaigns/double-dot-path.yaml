# expect: double-dot-path.yaml:6 dispersions[0].path | an empty key at character 8
scenario: ../../mc-scenario.yaml
runs: 10
seed: 1
dispersions:
  - {path: leader..north_m, dist: uniform, min: 0, max: 5}
