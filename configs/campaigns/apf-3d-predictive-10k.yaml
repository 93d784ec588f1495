# The 3D campaign (apf-3d-moving-obstacle-10k.yaml: the same scenario, draws, windows and
# requirements) with predictive avoidance's two switches set, for the tuning job that tunes the
# variant's numbers (configs/tuning/apf-3d-gains.yaml; a continuous optimiser cannot set a
# switch): the leader and the other followers are threats too, and the formation's turn is
# predicted (docs/MODEL.md, "Predictive avoidance"). While apf.predictive_avoidance.horizon_s is
# 0 (its default) the variant is off and these runs are the 3D campaign's, bit for bit.
name: apf-3d-predictive-10k
scenario: ../paper/apf-3d-moving-obstacle.yaml
runs: 10000
seed: 8000
sampling: latin_hypercube
dispersions:
  - {path: "leader.speed_mps", dist: uniform, min: 78, max: 87}
  - {path: "follower_initial[0].east_m", dist: normal, mean: 50, sd: 5}
  - {path: "follower_initial[1].east_m", dist: normal, mean: 100, sd: 5}
  - {path: "follower_initial[2].east_m", dist: normal, mean: -50, sd: 5}
  - {path: "follower_initial[3].east_m", dist: normal, mean: -100, sd: 5}
  - {path: "world.obstacles[0].north_m", dist: uniform, min: -260, max: -140}
  - {path: "world.obstacles[0].east_m", dist: normal, mean: 70, sd: 10}
  - {path: "world.obstacles[0].altitude_m", dist: normal, mean: 3048, sd: 5}
  - {path: "world.obstacles[0].radius_m", dist: truncated_normal, mean: 30, sd: 5, min: 20, max: 40}
  - {path: "world.obstacles[0].velocity_ned_mps", dist: normal, mean: [92.3111, 0, 0],
     sd: [2, 1, 0.2]}
  - {path: "schedule[0].time_s", dist: normal, mean: 20, sd: 2}
  - {path: "schedule[1].time_s", dist: normal, mean: 25, sd: 2}
  - {path: "schedule[2].time_s", dist: normal, mean: 70, sd: 3}
  - {path: "schedule[3].time_s", dist: normal, mean: 90, sd: 3}
  - {path: "apf.k_a", dist: log_uniform, min: 0.7, max: 1.4}
generators:
  obstacles:
    count: [0, 1]
    north_m: [-500, -300]
    east_m: [-120, 120]
    altitude_m: [3040, 3060]
    radius_m: [10, 25]
    tolerance_m: [20, 30]
    moving_probability: 1
    speed_mps: [90, 95]
    course_deg: [-2, 2]
disturbances:
  position_noise_m: 1.0
  dropout_probability: 0.05
# Law variant scope (docs/MODEL.md): when a tuner or an override sets
# apf.velocity.avoidance_cap_scale above 1, only obstacles' repulsions lift the caps. With the
# scale at its default (1) this changes nothing.
overrides: {apf.velocity.avoidance_cap_aircraft: 0, apf.predictive_avoidance.aircraft: 1,
            apf.predictive_avoidance.turn: 1}
requirements:
  - {metric: collision, stat: probability_upper95, max: 0.001}
  - {metric: obstacle_contact, stat: probability_upper95, max: 0.001}
  - {metric: min_separation_m, stat: p1, min: 5}
  # Every shape reached before the next order (the arrow's window is the paper's 45 s, as short
  # as 25 s over the draws: its own time cannot be bounded at 60 s, only its being reached),
  # and the stepped line astern within 60 s of its order.
  - {metric: formation_unreached, stat: probability_upper95, max: 0.01}
  - {metric: "time_to_formation_s[line_astern_stepped]", stat: p95, max: 60}
  - {metric: failed, stat: probability_upper95, max: 0.01}
budget: {wall_s_per_run: 60}
