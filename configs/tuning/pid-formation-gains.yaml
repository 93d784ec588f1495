# Tunes the six gains of the Sect. V formation PID loops against the PID campaign's
# requirements (time to formation p95 <= 70 s fails with the default gains): the objective on
# 64 runs, the requirements raced on up to 512; validated on 256 runs the optimiser never saw
# and certified on 10,000 fresh scenarios. Gains in file units (docs/CONFIG.md):
# lateral in deg of heading per m, forward in m/s per m, height in m/s per m.
name: pid-formation-gains
campaign: ../campaigns/pid-formation-1k.yaml
training_runs: 64      # the objective's batch: run ids 0-63
constraints:
  requirements: campaign
  stages: [64, 512]    # racing: run ids 0-511 at most
validation_runs: 256   # run ids 512-767
# The choice among the candidates that met every requirement on the training runs is made on
# fresh runs (the campaign's seed + 2): the three lowest objectives are each flown on 10,000
# (as many as the certification: a bound of 0.001 needs them) and the lowest that still meets
# every requirement there is the result (docs/TUNING.md).
selection: {candidates: 3, runs: 10000}
certification: {runs: 10000}
parameters:
  - {path: formation_pid.lateral.kp, min: 0.1, max: 2, initial: 0.4, scale: log}
  - {path: formation_pid.lateral.kd, min: 0.2, max: 10, initial: 1, scale: log}
  - {path: formation_pid.forward.kp, min: 0.1, max: 2, initial: 0.4, scale: log}
  - {path: formation_pid.forward.kd, min: 0.1, max: 3, initial: 0.5, scale: log}
  - {path: formation_pid.height.kp, min: 0.05, max: 1, initial: 0.25, scale: log}
  - {path: formation_pid.height.kd, min: 0.02, max: 1, initial: 0.1, scale: log}
objective:
  separation: {below_m: 20, weight: 2}
  formation_error: {weight: 0.1}
  time_to_formation: {weight: 0.1, not_reached_s: 200}
optimizer:
  method: cobyla
  max_evaluations: 400
  max_time_s: 14400         # a budget, not the stop: a time-stopped job is not reproducible
  xtol: 0.001
  ftol_rel: 0.0001
  initial_step: 0.15
