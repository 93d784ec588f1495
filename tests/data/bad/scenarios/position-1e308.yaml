# expect: position-1e308.yaml:4 leader.north_m | expected a number in [-1e+07, 1e+07]
duration_s: 30
leader:
  north_m: 1e308
