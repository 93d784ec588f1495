# expect: obstacle-far-away.yaml:5 world.obstacles[0].east_m | expected a number in [-1e+07, 1e+07]
duration_s: 30
world:
  obstacles:
    - {north_m: 100, east_m: -1e300, altitude_m: 3048, radius_m: 20}
