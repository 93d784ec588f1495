#include "wingman/leader.h"

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdint>

#include "lanes/guidance_stage.h"
#include "lanes/step_laws.h"

namespace wingman {

namespace {

/// The route's scalar part: the fly-by leg switching (no transcendental call but once per leg
/// and bank) and the leg's course and cross-track error, into `in`.
void RouteLeg(const LeaderGuidance& g, const Vec2& start_ne_m, double bank_rad, const LeaderView& v,
              LeaderPilotMemory* mem, laws::PilotInput<double>* in) {
  const int count = static_cast<int>(g.waypoints_ne_m.size());
  auto leg_from = [&](int k) { return k == 0 ? start_ne_m : g.waypoints_ne_m[k - 1]; };
  auto course_of = [&](int k) {
    const Vec2 d = g.waypoints_ne_m[k] - leg_from(k);
    return math::Atan2(d.y(), d.x());
  };
  // What depends on the leg alone and on the bank alone, worked out once (LeaderPilotMemory).
  auto lead_coefficient = [&] {
    mem->lead_per_speed2 = mem->turn_tan_half / (kG0 * mem->tan_bank);
  };
  auto leg = [&](int k) {
    if (mem->cached_leg != k) {
      mem->cached_leg = k;
      mem->leg_course_rad = course_of(k);
      mem->leg_sin = math::Sin(mem->leg_course_rad);
      mem->leg_cos = math::Cos(mem->leg_course_rad);
      mem->leg_from_ne_m = leg_from(k);
      mem->leg_to_ne_m = g.waypoints_ne_m[k];
      mem->leg_unit = (mem->leg_to_ne_m - mem->leg_from_ne_m).normalized();
      if (k + 1 < count) {
        const double turn = std::abs(WrapPi(course_of(k + 1) - mem->leg_course_rad));
        mem->turn_tan_half = math::Tan(0.5 * turn);
        lead_coefficient();
      }
    }
  };
  if (std::bit_cast<std::uint64_t>(mem->cached_bank_rad) !=
      std::bit_cast<std::uint64_t>(bank_rad)) {
    mem->cached_bank_rad = bank_rad;
    mem->tan_bank = math::Tan(bank_rad);
    lead_coefficient();
  }
  // Fly-by waypoints: the pilot rolls into the turn where its arc meets the next leg.
  double ground_speed = -1;  // worked out when needed
  while (mem->leg + 1 < count) {
    const int k = mem->leg;
    leg(k);
    const double remaining = (mem->leg_to_ne_m - v.pos_ne_m).dot(mem->leg_unit);
    // First a bound without a square root or a division: with s = |v_n| + |v_e|, at least
    // the ground speed, the lead below is at most s^2 tan(half turn) / (g tan(bank)) +
    // max(turn lead, 0) s, rounding included by far; a leg left farther than that stays.
    const double s =
        std::abs(v.ground_velocity_ne_mps.x()) + std::abs(v.ground_velocity_ne_mps.y());
    const double bound = s * s * mem->lead_per_speed2 + std::max(g.turn_lead_s, 0.0) * s;
    if (mem->lead_per_speed2 >= 0 && remaining > bound * (1 + 1e-9)) break;
    if (ground_speed < 0) ground_speed = v.ground_velocity_ne_mps.norm();
    const double radius = ground_speed * ground_speed / (kG0 * mem->tan_bank);
    const double lead = radius * mem->turn_tan_half + g.turn_lead_s * ground_speed;
    if (remaining > lead) break;
    ++mem->leg;
  }
  const int k = mem->leg;
  leg(k);
  const Vec2 right(-mem->leg_sin, mem->leg_cos);
  in->leg_course = mem->leg_course_rad;
  in->cross_track = (v.pos_ne_m - mem->leg_from_ne_m).dot(right);
  in->capture_distance = g.capture_distance_m;
  in->max_intercept = g.max_intercept_rad;
}

}  // namespace

void PilotInputOf(const LeaderGuidance& g, const Vec2& start_ne_m, double bank_rad,
                  const Vec2& wind_ne_mps, const LeaderView& v, LeaderPilotMemory* mem,
                  laws::PilotInput<double>* out) {
  // Written in place: a copy of it, bools and all, stalls on the stores just made.
  laws::PilotInput<double>& in = *out;
  in = {};
  in.route = g.mode == LeaderGuidanceMode::kRoute;
  in.track = g.mode == LeaderGuidanceMode::kTrack;
  in.capture_distance = 1.0;  // read in route mode only
  if (in.route) RouteLeg(g, start_ne_m, bank_rad, v, mem, &in);
  in.track_course = mem->course_rad;
  in.wind[0] = wind_ne_mps.x();
  in.wind[1] = wind_ne_mps.y();
  in.airspeed = v.airspeed_mps;
  in.psi = v.psi_rad;
}

double WindCorrectedHeading(double course_rad, const Vec2& wind_ne_mps, double airspeed_mps) {
  const double wind[2] = {wind_ne_mps.x(), wind_ne_mps.y()};
  return laws::WindCorrected(course_rad, wind, airspeed_mps);
}

double RouteCourse(const LeaderGuidance& g, const Vec2& start_ne_m, double bank_rad,
                   const LeaderView& v, LeaderPilotMemory* mem) {
  laws::PilotInput<double> in{};
  in.route = true;
  RouteLeg(g, start_ne_m, bank_rad, v, mem, &in);
  return laws::PilotCourse(in);
}

double LeaderHeadingTarget(const LeaderGuidance& g, const Vec2& start_ne_m, double bank_rad,
                           const Vec2& wind_ne_mps, const LeaderView& v, LeaderPilotMemory* mem) {
  laws::PilotInput<double> in;
  PilotInputOf(g, start_ne_m, bank_rad, wind_ne_mps, v, mem, &in);
  return laws::PilotHeading(in);
}

}  // namespace wingman
