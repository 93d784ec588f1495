# expect: overlapping-dispersion.yaml:9 dispersions[1].path | overlaps
scenario: ../../mc-scenario.yaml
runs: 10
seed: 1
dispersions:
  - path: leader
    dist: choice
    values: [{north_m: 0}, {north_m: 10}]
  - path: leader.north_m
    dist: uniform
    min: 0
    max: 5
