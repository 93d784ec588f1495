# Campaign on the paper's Sect. V.B PID scenario: 1,000 runs with dispersed manoeuvre timing,
# turn heading and climb rate, shape-change timing, the leader's speed, and wind with
# turbulence. The PID law gets ideal shared data (link effects apply to the APF law only).
name: pid-formation-1k
scenario: ../paper/pid-formation.yaml
runs: 1000
seed: 5000
sampling: latin_hypercube
dispersions:
  - {path: "leader.speed_mps", dist: uniform, min: 78, max: 87}
  - {path: "schedule[0].time_s", dist: uniform, min: 15, max: 25}
  - {path: "schedule[0].heading_deg", dist: uniform, min: 150, max: 210}
  - {path: "schedule[0].vertical_speed_mps", dist: uniform, min: 0, max: 3}
  - {path: "schedule[1].time_s", dist: uniform, min: 90, max: 120}
disturbances:
  # The 2D APF campaign's link, so that the two laws are compared like with like.
  position_noise_m: 1.0
  latency_s: 1.0
  dropout_probability: 0.05
  wind_mean_ned_mps: [0, -3, 0]
  turbulence_sd_mps: 0.5
requirements:
  - {metric: collision, stat: probability_upper95, max: 0.01}
  - {metric: min_separation_m, stat: p1, min: 10}
  # Every shape reached before the next order, and in 60 s: line astern's window is at least
  # 65 s (ordered at up to 25 s, echelon at 90 s or later), less the 5 s hold.
  - {metric: formation_unreached, stat: probability_upper95, max: 0.01}
  - {metric: time_to_formation_max_s, stat: p95, max: 60}
  - {metric: failed, stat: probability_upper95, max: 0.01}
budget: {wall_s_per_run: 60}
