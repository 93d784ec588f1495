# expect: duplicate-dispersion.yaml:7 dispersions[1].path | already dispersed by dispersions[0] (line 6)
scenario: ../../mc-scenario.yaml
runs: 10
seed: 1
dispersions:
  - {path: apf.k_a, dist: uniform, min: 0.5, max: 1}
  - {path: "apf.k_a", dist: uniform, min: 1, max: 2}
