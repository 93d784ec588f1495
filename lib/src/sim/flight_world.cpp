// A flight's world metrics: pair separations, clearances and their events (flight.h).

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

/// The squared length above which a metric that only changes below `reach` surely stays as it
/// is, rounding included, so that it needs no square root: +inf for an infinite reach and for
/// an open event (`open`), which every step updates; NaN for a NaN reach, which no length is
/// above (as no NaN length is above any).
double UnchangedBeyondSq(double reach, bool open) {
  return open ? std::numeric_limits<double>::infinity() : laws::UnchangedBeyondSq(reach);
}

/// A zone's shape for the world checks' laws.
laws::ZoneShape<double> ShapeOf(const NoFlyZone& z) {
  return {z.centre_ne_m.x(), z.centre_ne_m.y(), z.radius_m, z.floor_m, z.ceiling_m};
}

void Flight::Track(OpenEvents* o, std::size_t slot, bool active, double value, const Vec3& where,
                   EventKind k, int a, int b, int object) {
  Event& e = o->e[slot];
  if (active) {
    if (!o->on[slot]) {
      o->on[slot] = 1;
      e = StartEvent(k, a, b, object, now.t, kinematics);
      e.worst = std::numeric_limits<double>::infinity();
      if (opt.observer.event) opt.observer.event(e, false);
    }
    if (value < e.worst) {
      e.worst = value;
      e.worst_time_s = now.t;
      Place(&e, where);
    }
  } else if (o->on[slot]) {
    CloseEvent(o, slot, now.t);
  }
}

std::vector<std::pair<int, int>> Flight::Pairs() const {
  std::vector<std::pair<int, int>> out;
  for (const PairSeparation& pr : metrics.pairs) out.emplace_back(pr.a, pr.b);
  return out;
}

void Flight::BindNear(NearStage* stage, int l) {
  near = stage;
  near_lane = l;
  now.near_ran = false;
  if (!stage) return;
  *stage->Sep(l) = model.separation_limit_m;
  for (int z = 0; z < model.zones; ++z) {
    const laws::ZoneShape<double> g = ShapeOf(scenario.world.no_fly_zones[z]);
    const double geometry[5] = {g.north, g.east, g.radius, g.floor, g.ceiling};
    for (int j = 0; j < 5; ++j) stage->Zone(l, z)[j * NearStage::kRuns] = geometry[j];
  }
  ExchangeNear(true);
}

void Flight::SyncNear() {
  if (near) ExchangeNear(false);
}

void Flight::ExchangeNear(bool in) {
  constexpr int r = NearStage::kRuns;
  const int l = near_lane;
  auto move = [in](double& own, double& staged) {
    if (in) {
      staged = own;
    } else {
      own = staged;
    }
  };
  double *unchanged_sq = near->UnchangedBeyondSq(l), *least = near->Least(l), *when = near->When(l),
         *inside = near->Inside(l);
  for (std::size_t q = 0; q < model.pairs; ++q) {
    move(book.pair_unchanged_sq[q], unchanged_sq[q * r]);
    move(metrics.pairs[q].min_m, least[q * r]);
    move(metrics.pairs[q].time_s, when[q * r]);
  }
  for (int z = 0; z < model.zones; ++z) {
    ObjectClearance& run = metrics.no_fly_clearance[z];
    double* staged = near->ZoneLeast(l, z);
    double who = run.aircraft;
    move(run.min_m, staged[0]);
    move(who, staged[r]);
    move(run.time_s, staged[2 * r]);
    run.aircraft = static_cast<int>(who);
    for (int i = 0; i < model.aircraft; ++i) {
      const std::size_t slot = static_cast<std::size_t>(z) * model.aircraft + i,
                        k = model.pairs + slot;
      move(book.object_unchanged_sq[slot], unchanged_sq[k * r]);
      move(book.clearance[slot].min_m, least[k * r]);
      move(book.clearance[slot].time_s, when[k * r]);
      move(book.clearance[slot].inside_s, inside[k * r]);
    }
  }
}

void Flight::AttendPair(std::size_t q, double least, double* unchanged_sq) {
  const double sep = model.separation_limit_m;
  const PairSeparation& pr = metrics.pairs[q];
  const Vec3& pa = kinematics[pr.a].pos_ned_m;
  const Vec3& pb = kinematics[pr.b].pos_ned_m;
  const double d = std::sqrt((pa - pb).squaredNorm());  // PairCheck's
  const bool within = d < sep;
  if (within || book.separation.on[q]) {
    const Vec3 mid = 0.5 * (pa + pb);
    Track(&book.separation, q, within, d, mid, EventKind::kSeparation, pr.a, pr.b, -1);
    const bool hit = d < scenario.metrics.collision_distance_m;
    if (hit || book.collision.on[q]) {
      Track(&book.collision, q, hit, d, mid, EventKind::kCollision, pr.a, pr.b, -1);
    }
  }
  *unchanged_sq = UnchangedBeyondSq(std::max(least, sep), book.separation.on[q]);
}

bool Flight::AttendZone(int z, int i, double c, double least, double* unchanged_sq) {
  const std::size_t slot = static_cast<std::size_t>(z) * model.aircraft + i;
  if (c < 0.0 || book.object.on[slot]) {
    Track(&book.object, slot, c < 0.0, c, kinematics[i].pos_ned_m, EventKind::kNoFlyEntry, i, -1,
          z);
  }
  *unchanged_sq = UnchangedBeyondSq(std::max(least, 0.0) + scenario.world.no_fly_zones[z].radius_m,
                                    book.object.on[slot]);
  if (i > 0 && c < 0.0) {
    if (c < metrics.no_fly_deepest.min_m) metrics.no_fly_deepest = {i, c, now.t};
    return true;
  }
  return false;
}

void Flight::PairMetrics(std::uint64_t look) {
  constexpr int r = NearStage::kRuns;
  if (near) {
    const double* least = near->Least(near_lane);
    double* unchanged_sq = near->UnchangedBeyondSq(near_lane);
    for (std::uint64_t b = look; b != 0; b &= b - 1) {
      const int q = std::countr_zero(b);
      AttendPair(q, least[q * r], &unchanged_sq[q * r]);
    }
    return;
  }
  for (std::size_t q = 0; q < model.pairs; ++q) {
    PairSeparation& pr = metrics.pairs[q];
    const double d2 = (kinematics[pr.a].pos_ned_m - kinematics[pr.b].pos_ned_m).squaredNorm();
    if (laws::PairCheck<double>(d2, model.separation_limit_m, now.t, &pr.min_m, &pr.time_s,
                                &book.pair_unchanged_sq[q])) {
      AttendPair(q, pr.min_m, &book.pair_unchanged_sq[q]);
    }
  }
}

bool Flight::ZoneMetrics(std::uint64_t look, bool interval) {
  constexpr int r = NearStage::kRuns;
  bool any_inside = false;
  if (near) {
    const double* least = near->Least(near_lane);
    double* unchanged_sq = near->UnchangedBeyondSq(near_lane);
    for (std::uint64_t b = look; b != 0; b &= b - 1) {
      const int k = std::countr_zero(b);
      const int slot = k - static_cast<int>(model.pairs);
      const int z = slot / model.aircraft, i = slot % model.aircraft;
      const double c = laws::ZoneClearance<double>(kinematics[i].pos_ned_m.data(),
                                                   ShapeOf(scenario.world.no_fly_zones[z]),
                                                   true);  // ZoneCheck's
      any_inside |= AttendZone(z, i, c, least[k * r], &unchanged_sq[k * r]);
    }
    return any_inside;
  }
  for (int z = 0; z < model.zones; ++z) {
    const laws::ZoneShape<double> zone = ShapeOf(scenario.world.no_fly_zones[z]);
    ObjectClearance& run = metrics.no_fly_clearance[z];
    for (int i = 0; i < model.aircraft; ++i) {
      const std::size_t slot = static_cast<std::size_t>(z) * model.aircraft + i;
      AircraftClearance& ac = book.clearance[slot];
      double c = 0.0;
      bool near_check = false;
      const bool look_at = laws::ZoneCheck<double>(
          kinematics[i].pos_ned_m.data(), zone, now.t, model.dt, interval, &ac.min_m, &ac.time_s,
          &ac.inside_s, &book.object_unchanged_sq[slot], &c, &near_check);
      if (i > 0) {
        double who = run.aircraft;
        laws::LeastOf<double>(near_check, c, i, now.t, &run.min_m, &who, &run.time_s);
        run.aircraft = static_cast<int>(who);
      }
      if (look_at) any_inside |= AttendZone(z, i, c, ac.min_m, &book.object_unchanged_sq[slot]);
    }
  }
  return any_inside;
}

void Flight::ObstacleMetrics(bool interval) {
  // The obstacles' clearances (their centres at t).
  for (int q = model.zones; q < book.objects; ++q) {
    const int o = q - model.zones;
    const Obstacle& ob = scenario.world.obstacles[o];
    const Vec3 centre = CentreAt(ob, now.t);
    for (int i = 0; i < model.aircraft; ++i) {
      const Vec3& pos = kinematics[i].pos_ned_m;
      const std::size_t slot = static_cast<std::size_t>(q) * model.aircraft + i;
      // Every figure below changes only at a clearance under max(least so far, 0) (a
      // follower's least bounds the obstacle's from above); the clearance is at least the
      // distance to the centre less the radius.
      if ((pos - centre).squaredNorm() > book.object_unchanged_sq[slot]) continue;
      AircraftClearance& ac = book.clearance[slot];
      const bool open = book.object.on[slot];
      const double c = Clearance(ob, now.t, pos);
      if (c < ac.min_m) {
        ac.min_m = c;
        ac.time_s = now.t;
      }
      if (c < 0.0 && interval) ac.inside_s += model.dt;
      if (c < 0.0 || open) {
        Track(&book.object, slot, c < 0.0, c, pos, EventKind::kObstacleContact, i, -1, o);
      }
      book.object_unchanged_sq[slot] =
          UnchangedBeyondSq(std::max(ac.min_m, 0.0) + ob.radius_m, book.object.on[slot]);
      if (i == 0) continue;
      if (c < metrics.obstacle_clearance[o].min_m) metrics.obstacle_clearance[o] = {i, c, now.t};
      if (c < 0.0) book.touched[o * model.aircraft + i] = 1;
    }
  }
}

void Flight::WorldMetrics() {
  // Metrics at t that involve more than one aircraft or the world, from the positions at t
  // (kinematics holds them until the next Sense). A check changes its metrics only where its
  // distance is not beyond its threshold (laws::PairCheck, ZoneCheck: its least, when and
  // time inside); what it must then look at, its events and its threshold with them, is done
  // here (AttendPair, AttendZone). In a world stage (BindNear), the stage ran the checks' laws
  // of this step for eight runs at once, and only the checks it marked are attended, in the
  // same order: pairs, then the zones' clearances zone by zone; then the obstacles'.
  // Every aircraft's clearances count, the leader's included (its own events). The run's
  // obstacle and no-fly metrics are the followers' business: the manned leader flies its
  // schedule and avoids nothing.
  if (near && !now.near_ran) throw std::logic_error("WorldMetrics: the world stage did not run");
  now.near_ran = false;
  const bool interval = now.step < model.steps;  // the clearances hold over [t, t + dt)
  // Check k: pair k, then zone z's clearance of aircraft i at n_pairs + z * n + i.
  const std::uint64_t look = near ? *near->Look(near_lane) : 0;
  const std::uint64_t pair_checks =
      model.pairs >= 64 ? ~std::uint64_t{0} : (std::uint64_t{1} << model.pairs) - 1;
  PairMetrics(look & pair_checks);
  // Obstacles dropped during the run join after the pairs (the pair events of the step at
  // which one is dropped do not see it: StartEvent's phase), before the clearances.
  if (book.world_grew) {
    book.world_grew = false;
    GrowObjects();
    metrics.obstacle_clearance.resize(scenario.world.obstacles.size());
    book.touched.resize(scenario.world.obstacles.size() * model.aircraft, 0);
  }
  const bool any_inside = ZoneMetrics(look & ~pair_checks, interval);
  ObstacleMetrics(interval);
  if (any_inside && interval) metrics.no_fly_time_inside_s += model.dt;  // the interval [t, t + dt)
  ++peaks.recorded;
  peaks.last_recorded_s = now.t;
}

}  // namespace
}  // namespace wingman
