# Tunes the paper's 3D APF (Sect. VIII.B: a moving intruder closing at ~10 m/s relative,
# extra intruders overtaking from behind) against the 3D campaign's requirements: P(collision)
# and P(obstacle contact) upper 95 % bounds at most 0.001, the 1 % quantile of the least
# separation at least 5 m, time to formation p95 within 60 s, failed runs at most 1 %. The
# objective on 64 runs, each requirement a constraint raced on up to 4096; validated on 1024
# runs the optimiser never saw and certified on 10,000 fresh scenarios (another seed).
# Besides the paper's gains, radii and eq 23 caps it tunes two law variants started off, the
# time-to-contact repulsive radius of moving obstacles and the scale of the caps while an
# obstacle repels (the campaign restricts the scale to obstacles' repulsions), and predictive
# avoidance's horizon, buffer and cap scale, started at the best hand setting (8 s, 30 m, 3):
# the paper's avoidance cannot meet the contact bound (docs/TUNING.md, "Certified configs").
# Its campaign is the 3D one with the variant's switches set (the aircraft as threats, the turn
# predicted).
# Format: docs/TUNING.md.
name: apf-3d-gains
campaign: ../campaigns/apf-3d-predictive-10k.yaml
training_runs: 64       # the objective's batch: run ids 0-63
constraints:
  requirements: campaign
  stages: [64, 512, 4096]   # racing: run ids 0-4095 at most
validation_runs: 1024   # run ids 4096-5119
# The choice among the candidates that met every requirement on the training runs is made on
# fresh runs (the campaign's seed + 2): the three lowest objectives are each flown on 10,000
# (as many as the certification: a bound of 0.001 needs them) and the lowest that still meets
# every requirement there is the result (docs/TUNING.md).
selection: {candidates: 3, runs: 10000}
certification: {runs: 10000}   # seed 8001 (the campaign's + 1): none of the runs above
parameters:
  - {path: apf.k_a, min: 0.3, max: 3, initial: 1, scale: log}                      # eq 13
  - {path: apf.obstacle.k_r1, min: 2000, max: 2000000, initial: 20000, scale: log}  # eq 15
  - {path: apf.obstacle.k_r2, min: 2, max: 100, initial: 10, scale: log}
  - {path: apf.follower.k_r1, min: 2000, max: 200000, initial: 20000, scale: log}
  - {path: apf.follower.k_r2, min: 2, max: 50, initial: 10, scale: log}
  - {path: "world.obstacles[0].repulsive_radius_m", min: 45, max: 200, initial: 60}
  - {path: apf.radius.r_min_follower_m, min: 10, max: 40, initial: 20}             # eqs 20-21
  - {path: "apf.velocity.caps_mps[0]", min: 2, max: 15, initial: 5}                # eq 23
  - {path: "apf.velocity.caps_mps[1]", min: 3, max: 20, initial: 6}
  - {path: "apf.velocity.caps_mps[2]", min: 1, max: 10, initial: 3}
  # Law variants (docs/MODEL.md, "Law variants"), started off (the paper's law):
  - {path: apf.time_to_contact_s, min: 0, max: 20, initial: 0}              # 0 = off
  - {path: apf.velocity.avoidance_cap_scale, min: 1, max: 5, initial: 1}    # 1 = off
  - {path: apf.predictive_avoidance.horizon_s, min: 4, max: 12, initial: 8}
  - {path: apf.predictive_avoidance.buffer_m, min: 5, max: 60, initial: 30}
  - {path: apf.predictive_avoidance.cap_scale, min: 1, max: 5, initial: 3}
objective:
  separation: {below_m: 15, weight: 2}
  obstacle: {below_m: 20, weight: 2}      # per metre of clearance below 20 m
  formation_error: {weight: 0.1}
  time_to_formation: {weight: 0.1, not_reached_s: 200}
optimizer:
  method: cobyla
  max_evaluations: 300
  max_time_s: 14400         # a budget, not the stop: a time-stopped job is not reproducible
  xtol: 0.002
  ftol_rel: 0
  initial_step: 0.15
