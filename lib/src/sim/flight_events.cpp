// A flight's events, their phase and circumstances, and its exposure (flight.h).

#include "sim/flight.h"

#include <algorithm>
#include <array>
#include <bit>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <deque>
#include <functional>
#include <iomanip>
#include <limits>
#include <sstream>

#include "wingman/avoidance.h"
#include "wingman/math.h"

namespace wingman {
namespace {  // one translation unit with fly.cpp (lib/CMakeLists.txt: UNITY_GROUP flight)

void Flight::GrowObjects() {
  const int objects = model.zones + static_cast<int>(scenario.world.obstacles.size());
  for (int q = book.objects; q < objects; ++q) {
    for (int i = 0; i < model.aircraft; ++i) {
      AircraftClearance ac;
      ac.aircraft = i;
      ac.zone = q < model.zones;
      ac.object = ac.zone ? q : q - model.zones;
      book.clearance.push_back(ac);
      book.object_unchanged_sq.push_back(std::numeric_limits<double>::infinity());
      book.object.Grow(1);
    }
  }
  book.objects = objects;
}

void Flight::CloseEvent(OpenEvents* o, std::size_t slot, double t_end) {
  Event& e = o->e[slot];
  e.duration_s = t_end - e.start_s;
  if (e.kind == EventKind::kNoFlyEntry || e.kind == EventKind::kObstacleContact) {
    e.worst = -e.worst;  // tracked as the least clearance, reported as the depth
  }
  Record(e);
  o->on[slot] = 0;
}

void Flight::Record(const Event& e) {
  metrics.events.push_back(e);
  if (opt.observer.event) opt.observer.event(e, true);
}

// An event's place, phase and circumstances, from the state at t (docs/MONTECARLO.md).
void Flight::Place(Event* ev, const Vec3& where) const {
  ev->where_ned_m = where;
  ev->where_leader_m = leader_rotation.transpose() * (where - leader_kinematics().pos_ned_m);
}

// `state`: the kinematics whose positions and headings are the loops' state at the event (at t,
// or at t + dt for an event at the step's end).
Event Flight::StartEvent(EventKind k, int a, int b, int object, double t0,
                         const std::vector<Kinematics>& state) const {
  Event ev;
  ev.kind = k;
  ev.a = a;
  ev.b = b;
  ev.object = object;
  ev.start_s = t0;
  int followers_of[2];
  int nf = 0;
  if (a > 0) followers_of[nf++] = a;
  if (b > 0) followers_of[nf++] = b;
  if (scenario.law == FormationLaw::kApf) {
    // The first (follower, object) of the deepest, as one loop over both would find it.
    double deepest = 0.0;
    for (int j = 0; j < nf; ++j) {
      int q = -1;
      const double within = WithinRepulsion(followers_of[j], state[followers_of[j]].pos_ned_m, &q);
      if (within < deepest) {
        deepest = within;
        ev.phase = Phase::kAvoidance;
        ev.phase_zone = q < model.zones;
        ev.phase_object = ev.phase_zone ? q : q - model.zones;
      }
    }
  }
  const bool turning = LeaderTurning(state);
  ev.at_start.leader_turning = turning;
  if (ev.phase != Phase::kAvoidance) ev.phase = FlightPhase(turning);
  auto inside = [&](const Vec3& pos) {
    if (k == EventKind::kNoFlyEntry) return Clearance(scenario.world.no_fly_zones[object], pos) < 0;
    return InsideAnyZone(pos);
  };
  EventCircumstances& at = ev.at_start;
  at.leader_inside = inside(state[0].pos_ned_m);
  for (int j = 0; j < nf; ++j) {
    const int f = followers_of[j];
    const Craft& c = crafts[f];
    if (c.mode != FollowerMode::kFormation) continue;
    at.slot_inside =
        at.slot_inside || inside(SlotAt(leader_kinematics(), leader_rotation, shape.slots[f - 1]));
    if (model.link_period_s > 0) {
      const double age = now.t - c.data_time_s;
      at.link_age_s = std::max(at.link_age_s, age);
      at.link_stale = at.link_stale || age >= model.link_period_s - 1e-9;
      at.link_dropped = at.link_dropped || c.dropped;
    }
  }
  for (int x : {a, b}) {
    if (x >= 0 && now.t - crafts[x].last_saturated_s <= 1.0 + 1e-9) at.saturated = true;
  }
  if (k == EventKind::kObstacleContact && a > 0 && scenario.law == FormationLaw::kApf) {
    const std::size_t obstacles = scenario.world.obstacles.size();
    const std::size_t at_k = static_cast<std::size_t>(a) * obstacles + object;
    const bool sensed = at_k < book.first_sensed_s.size() && !std::isnan(book.first_sensed_s[at_k]);
    at.sensed_s = sensed ? book.first_sensed_s[at_k] : std::numeric_limits<double>::quiet_NaN();
    at.avoidable = sensed && book.avoidable_when_sensed[at_k];
    at.sensed_too_late = !at.avoidable;
  }
  return ev;
}

double Flight::WithinRepulsion(int f, const Vec3& pos, int* object) const {
  *object = -1;
  double deepest = 0.0;
  if (crafts[f].mode != FollowerMode::kFormation) return deepest;
  const Kinematics& kin = kinematics[f];
  for (int q = 0; q < book.objects; ++q) {
    // Within the repulsive radius: the repulsion acts on the follower.
    double within;
    if (q >= model.zones) {
      const Obstacle& ob = scenario.world.obstacles[q - model.zones];
      // With the time-to-contact variant, that radius at the follower's state now.
      const double r0 =
          scenario.apf.time_to_contact_s > 0
              ? ClosingSpeedRadius(ob.repulsive_radius_m, ob.radius_m,
                                   CentreAt(ob, now.t) - kin.pos_ned_m,
                                   ob.velocity_ned_mps - kin.vel_ned_mps,
                                   scenario.apf.time_to_contact_s, scenario.apf.planar)
              : ob.repulsive_radius_m;
      within = Clearance(ob, now.t, pos) - (r0 - ob.radius_m);
    } else {
      const NoFlyZone& z = scenario.world.no_fly_zones[q];
      within = Clearance(z, pos) - (z.repulsive_radius_m - z.radius_m);
    }
    if (within < deepest) {
      deepest = within;
      *object = q;
    }
  }
  return deepest;
}

bool Flight::LeaderTurning(const std::vector<Kinematics>& state) const {
  return std::abs(crafts[0].targets.heading_rad - state[0].psi_rad) > Deg(2) ||
         std::abs(leader_kinematics().phi_rad) > Deg(5);
}

Phase Flight::FlightPhase(bool turning) const {
  const FormationReach& reach = metrics.formations.back();
  if (!reach.reached_after_s)
    return metrics.formations.size() > 1 ? Phase::kShapeChange : Phase::kJoinUp;
  return turning ? Phase::kLeaderTurn : Phase::kSteady;
}

bool Flight::InsideAnyZone(const Vec3& pos) const {
  for (const NoFlyZone& z : scenario.world.no_fly_zones) {
    if (Clearance(z, pos) < 0) return true;
  }
  return false;
}

constexpr std::uint16_t Bit(Exposed k) {
  return static_cast<std::uint16_t>(1u << static_cast<int>(k));
}

constexpr std::uint16_t Bit(Phase airframe) {
  return static_cast<std::uint16_t>(
      1u << (static_cast<int>(Exposed::kAvoidance) + static_cast<int>(airframe)));
}

constexpr std::uint16_t kPhaseBits = Bit(Phase::kAvoidance) | Bit(Phase::kShapeChange) |
                                     Bit(Phase::kJoinUp) | Bit(Phase::kLeaderTurn) |
                                     Bit(Phase::kSteady);

// Every aircraft's flags as an event of it alone starting at t would have them (StartEvent, from
// the same state: the link's as this tick left it), and every pair's as one of the pair's: either
// aircraft's circumstance, avoidance when either is in it, else the flight's phase.
void Flight::SampleExposure() {
  const bool turning = LeaderTurning(kinematics);
  std::uint16_t common = Bit(FlightPhase(turning));
  if (turning) common |= Bit(Exposed::kLeaderTurning);
  if (InsideAnyZone(kinematics[0].pos_ned_m)) common |= Bit(Exposed::kLeaderInside);
  for (int i = 0; i < model.aircraft; ++i) {
    const Craft& c = crafts[i];
    std::uint16_t flags = common;
    if (now.t - c.last_saturated_s <= 1.0 + 1e-9) flags |= Bit(Exposed::kSaturated);
    if (i > 0 && c.mode == FollowerMode::kFormation) {
      int q = -1;
      if (scenario.law == FormationLaw::kApf &&
          WithinRepulsion(i, kinematics[i].pos_ned_m, &q) < 0.0) {
        flags = static_cast<std::uint16_t>((flags & ~kPhaseBits) | Bit(Phase::kAvoidance));
      }
      if (model.zones > 0 &&
          InsideAnyZone(SlotAt(leader_kinematics(), leader_rotation, shape.slots[i - 1]))) {
        flags |= Bit(Exposed::kSlotInside);
      }
      if (model.link_period_s > 0) {
        if (now.t - c.data_time_s >= model.link_period_s - 1e-9) flags |= Bit(Exposed::kLinkStale);
        if (c.dropped) flags |= Bit(Exposed::kLinkDropped);
      }
    }
    Expose(i, flags);
  }
  for (std::size_t q = 0; q < model.pairs; ++q) {
    std::uint16_t flags = exposure.flags[metrics.pairs[q].a] | exposure.flags[metrics.pairs[q].b];
    if (flags & Bit(Phase::kAvoidance)) {
      flags = static_cast<std::uint16_t>((flags & ~kPhaseBits) | Bit(Phase::kAvoidance));
    }
    Expose(model.aircraft + q, flags);
  }
}

void Flight::Expose(std::size_t u, std::uint16_t flags) {
  if (flags == exposure.flags[u]) return;
  HoldExposure(u, now.step);
  exposure.flags[u] = flags;
}

void Flight::HoldExposure(std::size_t u, long until) {
  const long held = until - exposure.since[u];
  for (unsigned b = exposure.flags[u]; b != 0 && held > 0; b &= b - 1) {
    exposure.steps[u][std::countr_zero(b)] += held;
  }
  exposure.since[u] = until;
}

// A shape's window closes (the next shape ordered, or the run's end) at the last recorded
// step: each follower that had not held its slot for the hold time by then is an event, with
// its place, phase and circumstances at that step.
void Flight::CloseFormationWindow() {
  if (!peaks.reach_open || metrics.formations.size() < 2 || peaks.recorded == 0) return;
  const FormationReach& reach = metrics.formations.back();
  const double end_s = peaks.last_recorded_s;
  const double now_s = now.t;
  now.t = end_s;  // the step the state is of, for StartEvent's circumstances
  for (int i = 1; i < model.aircraft; ++i) {
    const Craft& c = crafts[i];
    if (c.in_slot_since_s <= end_s - model.formation_hold_s + 1e-9) continue;  // held (NaN: not)
    Event e =
        StartEvent(EventKind::kFormationUnreached, i, -1,
                   static_cast<int>(metrics.formations.size()) - 1, reach.commanded_s, kinematics);
    e.duration_s = end_s - reach.commanded_s;
    e.worst = std::isfinite(c.window_worst_m) ? c.window_worst_m
                                              : std::numeric_limits<double>::quiet_NaN();
    e.worst_time_s = c.window_worst_s;
    e.final = c.slot_error_m;
    e.at_start.avoiding_s = c.window_avoiding_s;
    e.at_start.avoiding = c.window_avoiding_s > 0.0;
    Place(&e, kinematics[i].pos_ned_m);
    Record(e);
  }
  now.t = now_s;
  peaks.reach_open = false;
}

}  // namespace
}  // namespace wingman
