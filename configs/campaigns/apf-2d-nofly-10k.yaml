# Overnight-class campaign on the paper's Sect. VII.C scenario, the leader flown by a pilot on
# a route planned 600 m outside the known no-fly zone (configs/paper/apf-2d-nofly-route.yaml):
# 10,000 runs with dispersed starts, zone geometry (where the zone really is against the plan),
# what a pilot varies (the initial heading, the speed, how hard each turn is flown and when it
# is started), shape-change timing, gains, link effects and wind. About 28-30 s on 2 cores.
name: apf-2d-nofly-10k
scenario: ../paper/apf-2d-nofly-route.yaml
runs: 10000
seed: 4000
sampling: latin_hypercube
dispersions:
  # Initial conditions
  - {path: "leader.speed_mps", dist: uniform, min: 78, max: 87}
  - {path: "leader.heading_deg", dist: normal, mean: 0, sd: 2}
  - {path: "follower_initial[0].north_m", dist: normal, mean: 0, sd: 5}
  - {path: "follower_initial[0].east_m", dist: normal, mean: 50, sd: 5}
  - {path: "follower_initial[1].north_m", dist: normal, mean: 0, sd: 5}
  - {path: "follower_initial[1].east_m", dist: normal, mean: 100, sd: 5}
  - {path: "follower_initial[2].north_m", dist: normal, mean: 0, sd: 5}
  - {path: "follower_initial[2].east_m", dist: normal, mean: -50, sd: 5}
  - {path: "follower_initial[3].north_m", dist: normal, mean: 0, sd: 5}
  - {path: "follower_initial[3].east_m", dist: normal, mean: -100, sd: 5}
  # The no-fly zone
  - {path: "world.no_fly_zones[0].north_m", dist: normal, mean: 4000, sd: 50}
  - {path: "world.no_fly_zones[0].east_m", dist: normal, mean: -2000, sd: 50}
  - {path: "world.no_fly_zones[0].radius_m", dist: truncated_normal, mean: 1400, sd: 30,
     min: 1350, max: 1450}
  # The pilot: how hard the turns are flown (bank) and when they are started (early > 0)
  - {path: "leader_guidance.bank_deg", dist: uniform, min: 12, max: 18}
  - {path: "leader_guidance.turn_lead_s", dist: normal, mean: 0, sd: 3}
  # Shape-change timing
  - {path: "schedule[0].time_s", dist: uniform, min: 3, max: 10}
  - {path: "schedule[1].time_s", dist: truncated_normal, mean: 120, sd: 5, min: 105, max: 135}
  - {path: "schedule[1].shape", dist: choice, values: [box, diamond, vic]}
  # Gains
  - {path: "apf.k_a", dist: log_uniform, min: 0.7, max: 1.4}
disturbances:
  position_noise_m: 1.0
  latency_s: 1.0
  dropout_probability: 0.05
  wind_mean_ned_mps: [0, -3, 0]
  turbulence_sd_mps: 0.5
# What a formation-guidance engineer signs off: the followers' events, the leader's apart.
requirements:
  - {metric: collision, stat: probability_upper95, max: 0.001}
  - {metric: nfz_incursion, who: followers, while: leader_outside, stat: probability_upper95,
     max: 0.01}
  - {metric: nfz_incursion, who: leader, stat: probability_upper95, max: 0.01}
  - {metric: min_separation_m, stat: p1, min: 5}
  # Every shape reached before the next order (or the run's end), and 95 % of runs in every
  # ordered formation within 90 s of its order: the longest time these runs can show (vic's
  # window is at least 95 s, box's at least 95 s in 230 s runs, less the 5 s hold; a bound the
  # runs cannot show is refused at load).
  - {metric: formation_unreached, stat: probability_upper95, max: 0.01}
  - {metric: time_to_formation_max_s, stat: p95, max: 90}
  - {metric: failed, stat: probability_upper95, max: 0.01}
# The paper's 200 s run leaves a shape ordered at up to 135 s 60 s to form up: the runs are
# flown for 230 s so that every window is at least 95 s.
overrides: {duration_s: 230}
budget: {wall_s_per_run: 60}
