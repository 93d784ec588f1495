# Tunes the twelve APF gains and radii of the paper's 2D scenario (Sect. VII.C) against the
# overnight campaign's requirements (its dispersions, wind, link noise, latency and dropouts):
# the objective on 64 runs, each requirement a constraint raced on up to 4096 runs; then
# validates the result on 1024 runs the optimiser never saw and certifies it on 10,000 fresh
# scenarios (another seed). A tuned key replaces a campaign dispersion of the same key (here
# apf.k_a). Format: docs/TUNING.md.
name: apf-2d-gains
campaign: ../campaigns/apf-2d-nofly-10k.yaml
training_runs: 64       # the objective's batch: run ids 0-63
constraints:
  requirements: campaign
  stages: [64, 512, 4096]   # racing: run ids 0-4095 at most
validation_runs: 1024   # run ids 4096-5119
# The choice among the candidates that met every requirement on the training runs is made on
# fresh runs (the campaign's seed + 2): the two lowest objectives are each flown on 10,000
# (as many as the certification: a bound of 0.001 needs them) and the lowest that still meets
# every requirement there is the result (docs/TUNING.md).
selection: {candidates: 2, runs: 10000}
certification: {runs: 10000}   # seed 4001 (the campaign's + 1): none of the runs above
parameters:
  - {path: apf.k_a, min: 0.3, max: 3, initial: 1, scale: log}                   # eq 13
  - {path: apf.leader.k_r1, min: 2000, max: 200000, initial: 20000, scale: log}  # eq 15
  - {path: apf.leader.k_r2, min: 2, max: 50, initial: 10, scale: log}
  - {path: apf.follower.k_r1, min: 2000, max: 200000, initial: 20000, scale: log}
  - {path: apf.follower.k_r2, min: 2, max: 50, initial: 10, scale: log}
  - {path: apf.no_fly_zone.k_r1, min: 50000, max: 5000000, initial: 500000, scale: log}
  - {path: apf.no_fly_zone.k_r2, min: 100, max: 2500, initial: 500, scale: log}
  - {path: apf.radius.r_min_follower_m, min: 10, max: 40, initial: 20}
  - {path: "world.no_fly_zones[0].repulsive_radius_m", min: 2000, max: 4000, initial: 2800}
  - {path: "apf.velocity.caps_mps[1]", min: 3, max: 20, initial: 6}            # eq 23, lateral
  - {path: apf.control.lateral.kp, min: 1, max: 8, initial: 3}                  # deg per m/s
  - {path: apf.control.forward.kp, min: 0.3, max: 3, initial: 1}
objective:
  separation: {below_m: 15, weight: 2}          # per metre of separation below 15 m
  no_fly: {below_m: 100, weight: 0.05}          # per metre of clearance below 100 m
  formation_error: {weight: 0.1}                # per metre of RMS slot error
  time_to_formation: {weight: 0.1, not_reached_s: 200}
optimizer:
  method: cobyla
  max_evaluations: 300
  max_time_s: 14400         # a budget, not the stop: a time-stopped job is not reproducible
  xtol: 0.002
  ftol_rel: 0               # off: the objective is noisy at small steps; stop on xtol
  initial_step: 0.15
