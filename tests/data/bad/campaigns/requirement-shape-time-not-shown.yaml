# expect: requirement-shape-time-not-shown.yaml:6 requirements[0].max | time_to_formation_s[vic] p50 <= 25 s cannot be shown
scenario: ../../mc-scenario.yaml
runs: 10
seed: 1
requirements:
  - {metric: "time_to_formation_s[vic]", stat: p50, max: 25}
