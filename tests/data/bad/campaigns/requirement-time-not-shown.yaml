# expect: requirement-time-not-shown.yaml:8 requirements[0].max | the shape of schedule[0] ('vic') may be ordered as late as 7 s and its window may close at 30 s (the run's end), so a time to formation over 18 s (the window less the 5 s hold) is never seen, only 'never'; lengthen the run (duration_s >= 42 s) or bound the time at <= 18 s
scenario: ../../mc-scenario.yaml
runs: 10
seed: 1
dispersions:
  - {path: "schedule[0].time_s", dist: uniform, min: 3, max: 7}
requirements:
  - {metric: time_to_formation_max_s, stat: p95, max: 30}
