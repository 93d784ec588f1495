# Favia et al. (2023), Sect. VII.C, flown by a pilot on a planned route: the paper's scenario
# (configs/paper/apf-2d-nofly.yaml) with the leader's turns given as fly-by waypoints instead
# of heading commands at fixed times. The pilot holds each leg's ground track against the
# wind, captures it when off it, and rolls into each turn where its arc meets the next leg.
# The route is planned around the known zone: the corner north of it is placed so that the
# nominal arc (15 deg bank at 82.3 m/s: R = 2558 m) passes 600 m outside the zone's edge, and
# the first turn then starts near north 4000 m (t = 49 s; the paper's is at 40 s with a
# 15 deg bank that passes 300 m from the edge); the second corner puts the turn south near
# t = 128 s (the paper's 120 s). docs/MODEL.md, "The leader's pilot".
#
# The paper's text, on which this scenario rests:
# Favia et al. (2023), Sect. VII.C: 2D APF formation control with a no-fly zone.
# Leader at [0, 0, 3048 m] heading north, followers in wall; vic ordered at t = 5 s; a
# coordinated turn to -90 deg at t = 40 s that avoids the no-fly zone; a turn to -180 deg and
# a box at t = 120 s. No-fly zone: infinite cylinder, R = 1400 m at [4000, -2000] m, repulsive
# radius twice R (2800 m).
# Values the paper leaves out, chosen here: 50 m spacing; 200 s; the leader's bank limited to
# 15 deg so that its turn to the west clears the zone as the paper describes (with 30 deg its
# track would cross it); APF gains K_a, K_r1, K_r2 (docs/GUIDANCE.md).
name: apf-2d-nofly-route
description: Sect. VII.C of Favia et al. 2023 (2D APF, no-fly zone), the leader on a planned route
duration_s: 200
dt_s: 0.01
followers: 4
spacing_m: 50
initial_shape: wall
leader: {north_m: 0, east_m: 0, altitude_m: 3048, heading_deg: 0}
# The wall, written out so that campaigns can disperse each follower's start.
follower_initial:
  - {north_m: 0, east_m: 50, altitude_m: 3048, heading_deg: 0}
  - {north_m: 0, east_m: 100, altitude_m: 3048, heading_deg: 0}
  - {north_m: 0, east_m: -50, altitude_m: 3048, heading_deg: 0}
  - {north_m: 0, east_m: -100, altitude_m: 3048, heading_deg: 0}
formation_law: apf
apf:
  dimensions: 2
  solver: stencil
  rate_hz: 1
  grid: {half_extent_m: 300, spacing_m: 2}
  velocity: {gains: [0.15, 0.20, 0.15], caps_mps: [5, 6, 3]}  # eq 23 (the defaults, written out to be tuned)
autopilot:
  heading: {kp: 1.6, limit_deg: 15}
world:
  no_fly_zones:
    - {north_m: 4000, east_m: -2000, radius_m: 1400, repulsive_radius_m: 2800}
leader_guidance:
  mode: route
  waypoints: [[6560, 0], [6560, -7660], [0, -7660]]
  bank_deg: 15
schedule:
  - {time_s: 5, shape: vic}
  - {time_s: 120, shape: box}
metrics:
  formation_tolerance_m: 10
  formation_hold_s: 5
  collision_distance_m: 5
