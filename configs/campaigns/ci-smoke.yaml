# CI gate: a small campaign on the paper's Sect. VII.C 2D scenario (no-fly zone) with
# dispersed manoeuvre timing, no-fly-zone geometry, the attraction gain and the leader's speed,
# and link noise on the shared positions. The requirements hold for the default gains; CI fails
# when a change breaks them.
name: ci-smoke
scenario: ../paper/apf-2d-nofly.yaml
runs: 240
seed: 20230612
sampling: latin_hypercube
dispersions:
  - {path: "schedule[0].time_s", dist: uniform, min: 3, max: 8}
  - {path: "schedule[1].time_s", dist: normal, mean: 40, sd: 2}
  - {path: "schedule[2].time_s", dist: truncated_normal, mean: 120, sd: 5, min: 110, max: 130}
  - {path: "world.no_fly_zones[0].north_m", dist: normal, mean: 4000, sd: 50}
  - {path: "world.no_fly_zones[0].east_m", dist: normal, mean: -2000, sd: 50}
  - {path: "world.no_fly_zones[0].radius_m", dist: truncated_normal, mean: 1400, sd: 30,
     min: 1350, max: 1450}
  - {path: "apf.k_a", dist: log_uniform, min: 0.8, max: 1.25}
  - {path: "leader.speed_mps", dist: uniform, min: 80, max: 85}
disturbances:
  position_noise_m: 1.0
requirements:
  - {metric: collision, stat: probability_upper95, max: 0.05}
  - {metric: nfz_incursion, stat: probability_upper95, max: 0.10}
  - {metric: min_separation_m, stat: p1, min: 5}
  # The default gains leave 15 of these 240 runs without every ordered shape (6.25 %): they
  # count as "never" in the times to formation, and 10 % of the runs take 105 s or more to
  # hold the vic, so this regression gate bounds the share itself, vic's median and box's p90,
  # each within the longest time these runs can show (vic ordered at up to 8 s and box at
  # 110 s or later: 97 s; box at up to 130 s of a 200 s run: 65 s, less the 5 s hold; a bound
  # the runs cannot show is refused at load).
  - {metric: "time_to_formation_s[vic]", stat: p50, max: 60}
  - {metric: "time_to_formation_s[box]", stat: p90, max: 65}
  - {metric: formation_unreached, stat: probability, max: 0.10}
  - {metric: failed, stat: probability, max: 0.05}
budget: {wall_s_per_run: 30}
