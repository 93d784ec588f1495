# The certified 2D gains (configs/tuned/apf-2d.yaml: the same scenario, dispersions,
# disturbances, overrides and seed) with a requirement on how deep an aircraft may enter the
# no-fly zone, for `wingman estimate` (docs/ANALYSIS.md, "wingman estimate"): the rare case
# subset simulation estimates and crude sampling cannot.
name: apf-2d-tuned-deep-incursion
scenario: ../paper/apf-2d-nofly-route.yaml
runs: 10000
seed: 4001
sampling: latin_hypercube
dispersions:
  - {path: leader.speed_mps, dist: uniform, min: 78, max: 87}
  - {path: leader.heading_deg, dist: normal, mean: 0, sd: 2}
  - {path: "follower_initial[0].north_m", dist: normal, mean: 0, sd: 5}
  - {path: "follower_initial[0].east_m", dist: normal, mean: 50, sd: 5}
  - {path: "follower_initial[1].north_m", dist: normal, mean: 0, sd: 5}
  - {path: "follower_initial[1].east_m", dist: normal, mean: 100, sd: 5}
  - {path: "follower_initial[2].north_m", dist: normal, mean: 0, sd: 5}
  - {path: "follower_initial[2].east_m", dist: normal, mean: -50, sd: 5}
  - {path: "follower_initial[3].north_m", dist: normal, mean: 0, sd: 5}
  - {path: "follower_initial[3].east_m", dist: normal, mean: -100, sd: 5}
  - {path: "world.no_fly_zones[0].north_m", dist: normal, mean: 4000, sd: 50}
  - {path: "world.no_fly_zones[0].east_m", dist: normal, mean: -2000, sd: 50}
  - {path: "world.no_fly_zones[0].radius_m", dist: truncated_normal, mean: 1400, sd: 30, min: 1350, max: 1450}
  - {path: leader_guidance.bank_deg, dist: uniform, min: 12, max: 18}
  - {path: leader_guidance.turn_lead_s, dist: normal, mean: 0, sd: 3}
  - {path: "schedule[0].time_s", dist: uniform, min: 3, max: 10}
  - {path: "schedule[1].time_s", dist: truncated_normal, mean: 120, sd: 5, min: 105, max: 135}
  - {path: "schedule[1].shape", dist: choice, values: [box, diamond, vic]}
  - {path: apf.k_a, dist: log_uniform, min: 0.7, max: 1.4}
disturbances:
  position_noise_m: 1.0
  latency_s: 1.0
  dropout_probability: 0.05
  wind_mean_ned_mps: [0, -3, 0]
  turbulence_sd_mps: 0.5
requirements:
  # requirements[0]: no aircraft 450 m or more inside the no-fly zone (margin: the least
  # clearance of the zone + 450 m; a zone's clearance is negative inside): P about 5e-6, where
  # crude sampling would need about 2.5 million runs for a CoV of 0.3 (docs/ANALYSIS.md).
  - {metric: no_fly_min_clearance_m, stat: min, min: -450}
overrides: {duration_s: 230, apf.k_a: 1.4141736165122674, apf.leader.k_r1: 19219.763843971286, apf.leader.k_r2: 16.472063230962775, apf.follower.k_r1: 41755.993034572137, apf.follower.k_r2: 16.926151900457111, apf.no_fly_zone.k_r1: 265480.79118209111, apf.no_fly_zone.k_r2: 523.45537872621901, apf.radius.r_min_follower_m: 24.972200504570242, "world.no_fly_zones[0].repulsive_radius_m": 2745.741670059137, "apf.velocity.caps_mps[1]": 3.620506208100541, apf.control.lateral.kp: 3.8726297848468736, apf.control.forward.kp: 0.99001117545116535}
budget: {wall_s_per_run: 60}
