# expect: index-first-path.yaml:6 dispersions[0].path | starts with an index
scenario: ../../mc-scenario.yaml
runs: 10
seed: 1
dispersions:
  - {path: "[0].time_s", dist: uniform, min: 0, max: 5}
