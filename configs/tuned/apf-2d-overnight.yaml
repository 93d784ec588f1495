# The 2D APF gains of the uncapped tuning job, certified on 2026-12-22: the 2D campaign
# (configs/campaigns/apf-2d-nofly-10k.yaml) with the tuned values as overrides, drawn with the
# certification's seed, so that `wingman mc` flies the certification itself.
#   job:           configs/tuning/apf-2d-gains.yaml uncapped (JOBS=apf-2d-gains bash
#                  scripts/overnight.sh, commit 9a729cf): COBYLA converged after 115 evaluations;
#                  the selection rejected evaluation 115 (4 collisions in 10,000 fresh runs,
#                  seed 4002) and chose evaluation 101
#   journal:       sha256 e398ef1e57084956daf5eae6dd9a5123c4ed97cb435d24b776d8323d3ed7b456
#   certification: 10,000 fresh runs, seed 4001, every requirement met: collisions 3 (upper
#                  95 % 0.00088), followers' incursions 35, the leader's 12, p1 separation
#                  9.45 m, formation unreached 47 (0.0062), time to formation p95 89.5 s, failed 0
#   confirmation:  30,000 more fresh runs, seed 4003: collisions 6 (0.00044), every
#                  requirement met (docs/TUNING.md, "Certified configs")
name: apf-2d-overnight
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
  - {metric: collision, stat: probability_upper95, max: 0.001}
  - {metric: nfz_incursion, who: followers, while: leader_outside, stat: probability_upper95, max: 0.01}
  - {metric: nfz_incursion, who: leader, stat: probability_upper95, max: 0.01}
  - {metric: min_separation_m, stat: p1, min: 5}
  - {metric: formation_unreached, stat: probability_upper95, max: 0.01}
  - {metric: time_to_formation_max_s, stat: p95, max: 90}
  - {metric: failed, stat: probability_upper95, max: 0.01}
overrides: {duration_s: 230, apf.k_a: 1.4085709385137644, apf.leader.k_r1: 20981.134409023711, apf.leader.k_r2: 15.435312086772665, apf.follower.k_r1: 42548.480571354412, apf.follower.k_r2: 17.073482423444176, apf.no_fly_zone.k_r1: 290007.66717359977, apf.no_fly_zone.k_r2: 615.21644272547621, apf.radius.r_min_follower_m: 24.943334725139437, "world.no_fly_zones[0].repulsive_radius_m": 2786.278010865773, "apf.velocity.caps_mps[1]": 3.6102108300092075, apf.control.lateral.kp: 3.8482057974670578, apf.control.forward.kp: 0.99826927985913194}
budget: {wall_s_per_run: 60}
