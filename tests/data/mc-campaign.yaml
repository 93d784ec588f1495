name: mc-test
scenario: mc-scenario.yaml
runs: 24
seed: 7
sampling: latin_hypercube
dispersions:
  - {path: "schedule[0].time_s", dist: uniform, min: 3, max: 8}
  - {path: "schedule[1].heading_deg", dist: normal, mean: -30, sd: 10}
  - {path: "apf.k_a", dist: log_uniform, min: 0.7, max: 1.4}
  - {path: "spacing_m", dist: uniform_int, min: 40, max: 60}
  - {path: "schedule[0].shape", dist: choice, values: [vic, box, echelon_left]}
  - {path: "leader.north_m", dist: truncated_normal, mean: 0, sd: 50, min: -60, max: 60}
generators:
  manoeuvres: {count: [0, 1], time_s: [18, 25], heading_change_deg: [-20, 20]}
disturbances:
  position_noise_m: 0.5
  dropout_probability: 0.1
  wind_mean_ned_mps: [2, -1, 0]
  turbulence_sd_mps: 0.5
requirements:
  - {metric: collision, stat: probability_upper95, max: 0.5}
  - {metric: min_separation_m, stat: p5, min: 5}
statistics: {separation_threshold_m: 30}
