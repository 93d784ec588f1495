# expect: a-scenario.yaml:2 - | expected a campaign file, got a scenario file
name: mc-test
duration_s: 30
dt_s: 0.02
followers: 3
spacing_m: 50
initial_shape: wall
leader: {north_m: 0, east_m: 0, altitude_m: 3048, heading_deg: 0}
formation_law: apf
apf:
  dimensions: 2
  grid: {half_extent_m: 200, spacing_m: 2}
schedule:
  - {time_s: 5, shape: vic}
  - {time_s: 15, heading_deg: -30}
