# The 2D APF gains certified on 2026-12-22: the 2D campaign (configs/campaigns/apf-2d-nofly-10k.yaml)
# with the tuned values as overrides, drawn with the certification's seed, so that `wingman mc`
# flies the certification itself (run i here is run i of the certification store).
#   job:           configs/tuning/apf-2d-gains.yaml (sha256 6f0f55ed...b0767c393c3), COBYLA
#                  capped at 40,000 simulated runs as the main job runs it (scripts/main-job.sh,
#                  commit 3e3f413): 44 evaluations, the chosen one evaluation 33, the lowest
#                  objective of those that met every requirement on 4,096 training runs
#   journal:       out/tune-apf-2d/journal.tsv sha256 e13b0c50607933a06e6d15f87628942ffd48e78c081cdc92cedd9a58b9afe05e
#   certification: 10,000 fresh runs, seed 4001 (training and validation: seed 4000), every
#                  requirement met: collisions 3 of 10,000 (upper 95 % 0.00088 <= 0.001),
#                  followers' no-fly incursions with the leader outside 35 (0.0049 <= 0.01),
#                  the leader's own 12 (0.0021), least separation p1 9.41 m (>= 5),
#                  formation unreached 22 (0.0033 <= 0.01), time to formation p95 88.9 s
#                  (<= 90; 22 never = 0.22 %), failed 0.
#   confirmation:  see docs/TUNING.md, "Certified configs" (the collision verdict was within
#                  one event of failing: flown again on 30,000 more fresh runs, seed 4002).
name: apf-2d-tuned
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
overrides: {duration_s: 230, apf.k_a: 1.4141736165122674, apf.leader.k_r1: 19219.763843971286, apf.leader.k_r2: 16.472063230962775, apf.follower.k_r1: 41755.993034572137, apf.follower.k_r2: 16.926151900457111, apf.no_fly_zone.k_r1: 265480.79118209111, apf.no_fly_zone.k_r2: 523.45537872621901, apf.radius.r_min_follower_m: 24.972200504570242, "world.no_fly_zones[0].repulsive_radius_m": 2745.741670059137, "apf.velocity.caps_mps[1]": 3.620506208100541, apf.control.lateral.kp: 3.8726297848468736, apf.control.forward.kp: 0.99001117545116535}
budget: {wall_s_per_run: 60}
