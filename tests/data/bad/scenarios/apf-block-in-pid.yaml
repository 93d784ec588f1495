# expect: apf-block-in-pid.yaml:6 apf.rate_hz | between dt_s
duration_s: 30
dt_s: 0.01
formation_law: pid
apf:
  rate_hz: 1000
