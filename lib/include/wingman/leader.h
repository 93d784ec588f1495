#pragma once
/// The manned leader's pilot with a flight director: ground tracks held with a wind
/// correction angle, and routes of waypoints flown leg by leg with turn anticipation
/// (docs/MODEL.md, "The leader's pilot").

#include "wingman/scenario.h"

#include <limits>

namespace wingman {

/// What the pilot keeps in mind from one step to the next: one route's and start's (a memory
/// carried to another route or start would fly the legs and courses it has worked out for
/// the first; start another with a fresh one).
struct LeaderPilotMemory {
  int leg{0};            ///< route: the waypoint flown to
  double course_rad{0};  ///< track: the ground track ordered last (unwrapped)
  // Route: what depends on the leg alone (its course, that course's sine and cosine, the
  // turn onto the next leg) and on the bank alone, worked out once instead of every step:
  // the same operations on the same values, so the same bits.
  int cached_leg{-1};
  double leg_course_rad{0}, leg_sin{0}, leg_cos{0}, turn_tan_half{0};
  Vec2 leg_unit{Vec2::Zero()};                                  ///< the leg's direction, normalized
  Vec2 leg_from_ne_m{Vec2::Zero()}, leg_to_ne_m{Vec2::Zero()};  ///< its ends
  double cached_bank_rad{std::numeric_limits<double>::quiet_NaN()}, tan_bank{0};
  /// turn_tan_half / (g tan_bank), kept with them: the turn's lead per squared ground speed,
  /// for a cheap bound on it.
  double lead_per_speed2{0};
};

/// Where the leader is and how it moves, as its pilot sees it.
struct LeaderView {
  Vec2 pos_ne_m{Vec2::Zero()};
  Vec2 ground_velocity_ne_mps{Vec2::Zero()};
  double psi_rad{0};  ///< heading, unwrapped
  double airspeed_mps{0};
};

/// The heading that makes good the ground track `course_rad` in the mean wind `wind_ne_mps`:
/// psi = chi - asin(w_perp / V_a), w_perp the wind across the track (to its right).
[[nodiscard]] double WindCorrectedHeading(double course_rad, const Vec2& wind_ne_mps,
                                          double airspeed_mps);

/// The ground track the route asks for now, switching to the next leg once the remaining
/// distance to the waypoint is within the turn's lead R tan(|dchi| / 2) plus `turn_lead_s` of
/// ground speed (R = Vg^2 / (g tan bank)); the cross-track error e becomes an intercept of
/// atan(e / capture_distance_m), capped. `start_ne_m` is the first leg's start.
[[nodiscard]] double RouteCourse(const LeaderGuidance& g, const Vec2& start_ne_m, double bank_rad,
                                 const LeaderView& v, LeaderPilotMemory* memory);

/// The leader's heading target (unwrapped within pi of `v.psi_rad`) for modes track and route.
[[nodiscard]] double LeaderHeadingTarget(const LeaderGuidance& g, const Vec2& start_ne_m,
                                         double bank_rad, const Vec2& wind_ne_mps,
                                         const LeaderView& v, LeaderPilotMemory* memory);

}  // namespace wingman
