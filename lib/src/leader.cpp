#include "wingman/leader.h"

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdint>

namespace wingman {

double WindCorrectedHeading(double course_rad, const Vec2& wind_ne_mps, double airspeed_mps) {
  const Vec2 right(-math::Sin(course_rad), math::Cos(course_rad));
  const double across = wind_ne_mps.dot(right);
  if (airspeed_mps <= std::abs(across)) return course_rad;  // no heading makes the track good
  return course_rad - math::Asin(across / airspeed_mps);
}

double RouteCourse(const LeaderGuidance& g, const Vec2& start_ne_m, double bank_rad,
                   const LeaderView& v, LeaderPilotMemory* mem) {
  const int count = static_cast<int>(g.waypoints_ne_m.size());
  auto leg_from = [&](int k) { return k == 0 ? start_ne_m : g.waypoints_ne_m[k - 1]; };
  auto course_of = [&](int k) {
    const Vec2 d = g.waypoints_ne_m[k] - leg_from(k);
    return math::Atan2(d.y(), d.x());
  };
  auto leg = [&](int k) {  // leg k's constants, into the memory once per leg
    if (mem->cached_leg != k) {
      mem->cached_leg = k;
      mem->leg_course_rad = course_of(k);
      mem->leg_sin = math::Sin(mem->leg_course_rad);
      mem->leg_cos = math::Cos(mem->leg_course_rad);
      if (k + 1 < count) {
        const double turn = std::abs(WrapPi(course_of(k + 1) - mem->leg_course_rad));
        mem->turn_tan_half = math::Tan(0.5 * turn);
      }
    }
  };
  if (std::bit_cast<std::uint64_t>(mem->cached_bank_rad) !=
      std::bit_cast<std::uint64_t>(bank_rad)) {
    mem->cached_bank_rad = bank_rad;
    mem->tan_bank = math::Tan(bank_rad);
  }
  const double ground_speed = v.ground_velocity_ne_mps.norm();
  // Fly-by waypoints: the pilot rolls into the turn where its arc meets the next leg.
  while (mem->leg + 1 < count) {
    const int k = mem->leg;
    leg(k);
    const Vec2 d = g.waypoints_ne_m[k] - leg_from(k);
    const double remaining = (g.waypoints_ne_m[k] - v.pos_ne_m).dot(d.normalized());
    const double radius = ground_speed * ground_speed / (kG0 * mem->tan_bank);
    const double lead = radius * mem->turn_tan_half + g.turn_lead_s * ground_speed;
    if (remaining > lead) break;
    ++mem->leg;
  }
  const int k = mem->leg;
  leg(k);
  const double chi = mem->leg_course_rad;
  const Vec2 right(-mem->leg_sin, mem->leg_cos);
  const double cross_track = (v.pos_ne_m - leg_from(k)).dot(right);
  const double intercept = std::clamp(math::Atan(cross_track / g.capture_distance_m),
                                      -g.max_intercept_rad, g.max_intercept_rad);
  return chi - intercept;
}

double LeaderHeadingTarget(const LeaderGuidance& g, const Vec2& start_ne_m, double bank_rad,
                           const Vec2& wind_ne_mps, const LeaderView& v, LeaderPilotMemory* mem) {
  const double course = g.mode == LeaderGuidanceMode::kRoute
                            ? RouteCourse(g, start_ne_m, bank_rad, v, mem)
                            : mem->course_rad;
  const double psi = WindCorrectedHeading(course, wind_ne_mps, v.airspeed_mps);
  if (g.mode == LeaderGuidanceMode::kTrack) {
    // The ordered track is unwrapped (it carries the turn's direction): keep its winding.
    return psi;
  }
  return v.psi_rad + WrapPi(psi - v.psi_rad);
}

}  // namespace wingman
