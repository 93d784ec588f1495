# expect: path-index-overflow.yaml:6 dispersions[0].path | index 99999999999999999999 is too large
scenario: ../../mc-scenario.yaml
runs: 10
seed: 1
dispersions:
  - {path: "schedule[99999999999999999999].time_s", dist: uniform, min: 1, max: 2}
