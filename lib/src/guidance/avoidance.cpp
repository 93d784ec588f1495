#include "wingman/avoidance.h"

#include <algorithm>
#include <cmath>
#include <optional>

#include "wingman/math.h"

namespace wingman {
namespace {

// Every product and sum written out in one order (docs/MODEL.md, "Arithmetic"), not left to
// Eigen's packet choices.
double Dot(const Vec3& a, const Vec3& b) { return (a.x() * b.x() + a.y() * b.y()) + a.z() * b.z(); }
Vec3 Cross(const Vec3& a, const Vec3& b) {
  return {a.y() * b.z() - a.z() * b.y(), a.z() * b.x() - a.x() * b.z(),
          a.x() * b.y() - a.y() * b.x()};
}
double Norm(const Vec3& a) { return std::sqrt(Dot(a, a)); }

/// Below this, two unit vectors' cross product (squared) counts as parallel, and a unit
/// direction's component along a unit normal (squared) as none.
constexpr double kParallel = 1e-18;

/// How far `x` lies outside `h` (negative inside).
double Violation(const HalfSpace& h, const Vec3& x) { return Dot(h.point - x, h.normal); }

/// A unit vector normal to the unit `e`, to its right in the horizontal plane where it has one.
Vec3 SideOf(const Vec3& e) {
  const Vec3 side = Cross(Vec3::UnitZ(), e);  // down x e: right of a forward e
  const double n = Norm(side);
  return n > 1e-9 ? Vec3(side / n) : Vec3::UnitY();
}

// The incremental programs of RVO2 (van den Berg et al. 2011, after Seidel), each over the
// first `count` half-spaces `h` and the ball |x| <= radius that bounds them. `target`: the point
// to be nearest (direction false), or the unit direction in which to go furthest (true).

/// On the line point + t dir (|dir| = 1). False when nothing on it is feasible; `*out` is
/// written only on success.
bool LineProgram(const HalfSpace* h, std::size_t count, const Vec3& point, const Vec3& dir,
                 double radius, const Vec3& target, bool direction, Vec3* out) {
  const double along = Dot(point, dir);
  const double disc = along * along + radius * radius - Dot(point, point);
  if (disc < 0) return false;  // the line misses the ball
  const double root = std::sqrt(disc);
  double lo = -along - root, hi = -along + root;
  for (std::size_t i = 0; i < count; ++i) {
    // (point + t dir - p_i) . n_i >= 0, i.e. t (dir . n_i) >= (p_i - point) . n_i.
    const double num = Dot(h[i].point - point, h[i].normal);
    const double den = Dot(dir, h[i].normal);
    if (den * den <= kParallel) {
      if (num > 0) return false;  // parallel to the line and excluding it
      continue;
    }
    const double t = num / den;
    if (den > 0) {
      lo = std::max(lo, t);
    } else {
      hi = std::min(hi, t);
    }
    if (lo > hi) return false;
  }
  double t;
  if (direction) {
    t = Dot(target, dir) > 0 ? hi : lo;
  } else {
    t = std::clamp(Dot(dir, target - point), lo, hi);
  }
  *out = point + t * dir;
  return true;
}

/// On the plane of `on` (its boundary). False when nothing on it is feasible: `*failed` is then
/// the index of the half-space that left nothing (`count` when the plane misses the ball) and
/// `*out` the best over those before it.
bool PlaneProgram(const HalfSpace* h, std::size_t count, const HalfSpace& on, double radius,
                  const Vec3& target, bool direction, Vec3* out, std::size_t* failed) {
  const Vec3& n = on.normal;
  const double dist = Dot(on.point, n);  // the plane's signed distance from the origin
  *failed = count;
  if (dist * dist > radius * radius) return false;
  const double disc_r2 = radius * radius - dist * dist;  // the disc the ball cuts from it
  const Vec3 centre = dist * n;
  if (direction) {
    const Vec3 in_plane = target - Dot(target, n) * n;
    const double l2 = Dot(in_plane, in_plane);
    *out = l2 > kParallel ? Vec3(centre + std::sqrt(disc_r2 / l2) * in_plane) : centre;
  } else {
    const Vec3 x = target + Dot(on.point - target, n) * n;  // the projection onto the plane
    const Vec3 off = x - centre;
    const double l2 = Dot(off, off);
    *out = Dot(x, x) > radius * radius && l2 > 0 ? Vec3(centre + std::sqrt(disc_r2 / l2) * off) : x;
  }
  for (std::size_t i = 0; i < count; ++i) {
    if (!(Violation(h[i], *out) > 0)) continue;
    const Vec3 cross = Cross(h[i].normal, n);
    *failed = i;
    if (Dot(cross, cross) <= kParallel) return false;  // parallel, and it excludes the plane
    const Vec3 dir = cross / Norm(cross);
    const Vec3 across = Cross(dir, n);  // in the plane, normal to the line of the two
    const Vec3 point =
        on.point + (Dot(h[i].point - on.point, h[i].normal) / Dot(across, h[i].normal)) * across;
    if (!LineProgram(h, i, point, dir, radius, target, direction, out)) return false;
  }
  *failed = count;
  return true;
}

/// In the whole space. Returns `count` on success, else the index of the half-space that left
/// nothing feasible; `*out` then holds the best over those before it.
std::size_t SpaceProgram(const HalfSpace* h, std::size_t count, double radius, const Vec3& target,
                         bool direction, Vec3* out) {
  if (direction) {
    *out = radius * target;
  } else if (Dot(target, target) > radius * radius) {
    *out = (radius / Norm(target)) * target;
  } else {
    *out = target;
  }
  for (std::size_t i = 0; i < count; ++i) {
    if (!(Violation(h[i], *out) > 0)) continue;
    const Vec3 keep = *out;
    std::size_t failed;
    if (!PlaneProgram(h, i, h[i], radius, target, direction, out, &failed)) {
      *out = keep;
      return i;
    }
  }
  return count;
}

/// The program of the decision space: the whole space, or the plane z = 0 when `planar`.
std::size_t Program(const std::vector<HalfSpace>& h, double radius, const Vec3& target,
                    bool direction, bool planar, Vec3* out) {
  if (planar) {
    const HalfSpace ground{Vec3::Zero(), Vec3::UnitZ()};
    std::size_t failed;
    (void)PlaneProgram(h.data(), h.size(), ground, radius, target, direction, out, &failed);
    return failed;
  }
  return SpaceProgram(h.data(), h.size(), radius, target, direction, out);
}

/// RVO2-3D's fourth program: from `*out`, the best over the half-spaces before `begin`, the
/// point that minimises the largest violation of those from `hard` on, the first `hard` (the
/// box) kept hard. Each half-space i that is violated by more than the least so far is made
/// the objective (go furthest along its normal) under the bisectors of it and every soft
/// half-space before it (where their violation is no larger than its), and the box.
void LeastViolation(const std::vector<HalfSpace>& h, std::size_t begin, std::size_t hard,
                    double radius, bool planar, std::vector<HalfSpace>* projected, Vec3* out) {
  double least = 0;
  for (std::size_t i = begin; i < h.size(); ++i) {
    if (!(Violation(h[i], *out) > least)) continue;
    projected->assign(h.begin(), h.begin() + static_cast<std::ptrdiff_t>(hard));
    for (std::size_t j = hard; j < i; ++j) {
      HalfSpace b;
      const Vec3 cross = Cross(h[j].normal, h[i].normal);
      if (Dot(cross, cross) <= kParallel) {
        if (Dot(h[i].normal, h[j].normal) > 0) continue;  // the same way: never the larger
        b.point = 0.5 * (h[i].point + h[j].point);
      } else {
        // A point on the line where the two boundaries meet.
        const Vec3 across = Cross(cross, h[i].normal);
        b.point = h[i].point +
                  (Dot(h[j].point - h[i].point, h[j].normal) / Dot(across, h[j].normal)) * across;
      }
      const Vec3 d = h[j].normal - h[i].normal;
      b.normal = d / Norm(d);
      projected->push_back(b);
    }
    const Vec3 keep = *out;
    // Cannot fail in exact arithmetic (the previous answer is feasible); if rounding says
    // otherwise, the previous answer stands.
    if (Program(*projected, radius, h[i].normal, true, planar, out) < projected->size()) {
      *out = keep;
    }
    least = Violation(h[i], *out);
  }
}

/// The relative track's polyline (TurnedTrack): its vertices at tau_j = j horizon / kTurnSteps.
constexpr int kTurnSteps = 16;

/// x turned by a about the down axis, given sin a and cos a: forward towards right for a > 0.
Vec3 TurnedBy(const Vec3& x, double sin_a, double cos_a) {
  return {cos_a * x.x() - sin_a * x.y(), sin_a * x.x() + cos_a * x.y(), x.z()};
}

/// sin and cos of a_j = omega tau_j / 2 at the polyline's vertices, for every threat of a tick.
struct TurnTable {
  double omega{0}, step_s{0}, horizon_s{0};
  double bend{0};  ///< |1 - k e^(ia)| <= a + a^2 / 6 at the horizon: how far a chord turns off w
  double sin_a[kTurnSteps + 1], cos_a[kTurnSteps + 1];
  double chord[kTurnSteps + 1];  ///< tau_j k(tau_j) = 2 sin a_j / omega
  // Over the horizon, or half a turn when that is shorter (k stays above 2 / pi).
  TurnTable(double omega_rps, double horizon)
      : omega(omega_rps),
        step_s(std::min(horizon, kPi / std::abs(omega_rps)) / kTurnSteps),
        horizon_s(step_s * kTurnSteps) {
    const double a = 0.5 * std::abs(omega) * horizon_s;
    bend = a + a * a / 6.0;
    for (int j = 0; j <= kTurnSteps; ++j) {
      math::SinCos(0.5 * omega * (j * step_s), &sin_a[j], &cos_a[j]);
      chord[j] = 2.0 * sin_a[j] / omega;
    }
  }
  /// The displacement over tau_j of a velocity x that turns at omega: the chord
  /// (2 sin a / omega) R(a) x of its horizontal part, tau x_z of its vertical one.
  [[nodiscard]] Vec3 Moved(int j, const Vec3& x) const {
    const Vec3 h = chord[j] * TurnedBy(x, sin_a[j], cos_a[j]);
    return {h.x(), h.y(), (j * step_s) * x.z()};
  }
};

TurnedEncounter Encounter(const TurnTable& tt, const Vec3& r, const Vec3& threat_vel,
                          bool threat_turns, const Vec3& own_vel, double radius, bool problem) {
  TurnedEncounter e;
  e.miss_m = Norm(r);
  if (!problem) {
    // No conflict can be when the track cannot come within the radius: |d(tau) - r| is at
    // most tau |v_T - w|, plus tau |w| |1 - k e^(ia)| for a threat that flies straight.
    const double reach = tt.horizon_s * (Norm(threat_vel - own_vel) +
                                         (threat_turns ? 0.0 : tt.bend * Norm(own_vel)));
    if (e.miss_m - reach >= radius) return e;
  }
  const double r2 = radius * radius;
  double least2 = e.miss_m * e.miss_m;
  Vec3 a = r;  // the segment's start, d(tau_{j-1})
  for (int j = 1; j <= kTurnSteps; ++j) {
    // d(tau) = r + (what the threat moved) - (what the follower moved).
    const Vec3 b = threat_turns ? Vec3(r + tt.Moved(j, threat_vel - own_vel))
                                : Vec3(r + (j * tt.step_s) * threat_vel - tt.Moved(j, own_vel));
    const Vec3 seg = b - a;
    const double l2 = Dot(seg, seg);
    const double along = l2 > 0 ? -Dot(a, seg) / l2 : 0.0;  // the segment's closest point
    const double f = std::clamp(along, 0.0, 1.0);
    const Vec3 nearest = a + f * seg;
    const double dist2 = Dot(nearest, nearest);
    if (along > 0 && dist2 < r2) e.conflict = true;  // closing, and within the radius
    if (dist2 < least2) {
      least2 = dist2;
      e.t_s = ((j - 1) + f) * tt.step_s;
    }
    a = b;
  }
  e.miss_m = std::sqrt(least2);
  if (!problem) return e;
  // The straight problem at tau_c: the threat seen rotated by -a_c, the horizontal velocities
  // scaled by k(tau_c) (the follower's; a threat that turns too, its own).
  double sin_c = 0, cos_c = 1;
  if (e.t_s > 0) math::SinCos(0.5 * tt.omega * e.t_s, &sin_c, &cos_c);
  e.scale = e.t_s > 0 ? 2.0 * sin_c / (tt.omega * e.t_s) : 1.0;
  e.r_m = TurnedBy(r, -sin_c, cos_c);
  e.threat_vel_mps = threat_turns
                         ? Vec3(e.scale * threat_vel.x(), e.scale * threat_vel.y(), threat_vel.z())
                         : TurnedBy(threat_vel, -sin_c, cos_c);
  return e;
}

}  // namespace

TurnedEncounter TurnedTrack(const Vec3& r_m, const Vec3& threat_vel_mps, bool threat_turns,
                            const Vec3& own_vel_mps, double omega_rps, double radius_m,
                            double horizon_s) {
  return Encounter(TurnTable(omega_rps, horizon_s), r_m, threat_vel_mps, threat_turns, own_vel_mps,
                   radius_m, true);
}

ClosestApproach Cpa(const Vec3& r, const Vec3& v) {
  ClosestApproach c;
  const double v2 = Dot(v, v);
  c.t_s = v2 > 0 ? -Dot(r, v) / v2 : 0.0;
  c.miss_m = Norm(r + c.t_s * v);
  return c;
}

bool InConflict(const Vec3& r, const Vec3& v, double radius_m, double horizon_s) {
  const ClosestApproach c = Cpa(r, v);
  if (!(c.t_s > 0) || !(c.miss_m < radius_m)) return false;
  const double entry_s = c.t_s - std::sqrt((radius_m * radius_m - c.miss_m * c.miss_m) / Dot(v, v));
  return entry_s < horizon_s;
}

bool AvoidableByTheBox(const Vec3& follower_ned_m, double psi_rad, const Vec3& leader_vel_ned_mps,
                       const Vec3& obstacle_ned_m, const Vec3& obstacle_vel_ned_mps,
                       double radius_m, const Vec3& cap_mps, double horizon_s, bool planar) {
  const Vec3 r = obstacle_ned_m - follower_ned_m;
  if (Dot(r, r) <= radius_m * radius_m) return false;
  double s, c;
  math::SinCos(psi_rad, &s, &c);
  const int corners = planar ? 4 : 8;
  for (int k = 0; k < corners; ++k) {
    // The corner (+-cap_x, +-cap_y, +-cap_z) of the heading frame, in NED.
    const double fwd = (k & 1 ? 1 : -1) * cap_mps.x(), right = (k & 2 ? 1 : -1) * cap_mps.y();
    const double down = planar ? 0.0 : (k & 4 ? 1 : -1) * cap_mps.z();
    const Vec3 u(c * fwd - s * right, s * fwd + c * right, down);
    const Vec3 own = leader_vel_ned_mps + u;
    if (!InConflict(r, obstacle_vel_ned_mps - own, radius_m, horizon_s)) return true;
  }
  return false;
}

HalfSpace OrcaHalfSpace(const Vec3& p, const Vec3& v, double radius, double horizon_s,
                        double step_s, const Vec3& velocity, double responsibility) {
  const double dist2 = Dot(p, p), r2 = radius * radius;
  Vec3 n, u;
  if (dist2 > r2) {
    // The velocity obstacle: the cone from the origin around p of half-angle asin(R / |p|),
    // cut off by the sphere of radius R / tau around p / tau.
    const Vec3 w = v - p / horizon_s;  // from the cut-off sphere's centre
    const double w2 = Dot(w, w), wp = Dot(w, p);
    if (wp < 0 && wp * wp > r2 * w2) {
      // Nearest the cut-off sphere.
      const double wl = std::sqrt(w2);
      n = w / wl;
      u = (radius / horizon_s - wl) * n;
    } else {
      // Nearest the cone's side, in the plane of p and v.
      const double dist = std::sqrt(dist2);
      const Vec3 e = p / dist;
      const Vec3 perp = v - Dot(v, e) * e;
      const double pl = Norm(perp);
      const Vec3 f = pl > 1e-9 * (1.0 + Norm(v)) ? Vec3(perp / pl) : SideOf(e);
      const double sin_a = radius / dist, cos_a = std::sqrt(dist2 - r2) / dist;
      n = cos_a * f - sin_a * e;  // the side's outward normal
      u = -Dot(v, n) * n;
    }
  } else {
    // Already within the radius: leave it within one step.
    const Vec3 w = v - p / step_s;
    const double wl = Norm(w);
    const double pl = Norm(p);
    n = wl > 0 ? Vec3(w / wl) : pl > 0 ? Vec3(-p / pl) : Vec3(-Vec3::UnitX());
    u = (radius / step_s - wl) * n;
  }
  return {velocity + responsibility * u, n};
}

VelocityChoice NearestVelocity(const std::vector<HalfSpace>& half_spaces, const Vec3& preferred,
                               const Vec3& cap, bool planar, VelocityScratch* scratch) {
  // The box's faces first (hard), then the half-spaces in their order; the ball holds the box.
  std::vector<HalfSpace>& h = scratch->planes;
  h.clear();
  const int axes = planar ? 2 : 3;
  for (int k = 0; k < axes; ++k) {
    const Vec3 e = Vec3::Unit(k);
    h.push_back({cap[k] * e, -e});  // v_k <= cap_k
    h.push_back({-cap[k] * e, e});  // v_k >= -cap_k
  }
  const std::size_t hard = h.size();
  h.insert(h.end(), half_spaces.begin(), half_spaces.end());
  const Vec3 box(cap.x(), cap.y(), planar ? 0.0 : cap.z());
  const double radius = 2.0 * Norm(box);
  Vec3 target = preferred;
  if (planar) target.z() = 0.0;
  VelocityChoice c;
  const std::size_t failed = Program(h, radius, target, false, planar, &c.velocity);
  if (failed < h.size()) {
    c.feasible = false;
    LeastViolation(h, failed, hard, radius, planar, &scratch->projected, &c.velocity);
  }
  for (std::size_t i = hard; i < h.size(); ++i) {
    c.violation_mps = std::max(c.violation_mps, Violation(h[i], c.velocity));
  }
  return c;
}

VelocityChoice NearestVelocity(const std::vector<HalfSpace>& half_spaces, const Vec3& preferred,
                               const Vec3& cap, bool planar) {
  VelocityScratch scratch;
  return NearestVelocity(half_spaces, preferred, cap, planar, &scratch);
}

AvoidanceOutcome AvoidPredicted(const PredictiveAvoidanceSpec& p, const VelocityCommandGains& v,
                                bool planar, double step_s, double sensing_range_m,
                                const FollowerState& self, const Vec3& leader_vel_ned_mps,
                                const std::vector<Threat>& threats, ApfCommand* command,
                                VelocityScratch* scratch) {
  AvoidanceOutcome out;
  if (!p.On() || threats.empty()) return out;
  // The follower's heading frame (forward, right, down), eq 24's.
  double s, c;
  math::SinCos(self.psi_rad, &s, &c);
  auto to_frame = [&](const Vec3& x) {
    return Vec3(c * x.x() + s * x.y(), -s * x.x() + c * x.y(), planar ? 0.0 : x.z());
  };
  const Vec3 leader_vel = to_frame(leader_vel_ned_mps);
  const Vec3 own_vel = to_frame(self.vel_ned_mps);
  const Vec3 velocity_now = own_vel - leader_vel;  // relative to the leader, as the command
  const Vec3 preferred(command->forward_mps, command->lateral_mps, planar ? 0.0 : -command->up_mps);
  const Vec3 wanted_vel = leader_vel + preferred;  // the velocity the command asks for
  const Vec3 box = v.cap_mps * p.cap_scale;
  std::vector<HalfSpace>& planes = scratch->input;
  planes.clear();
  const bool turning = p.turn && self.turn_rate_rps != 0.0;
  std::optional<TurnTable> turn;
  if (turning) turn.emplace(self.turn_rate_rps, p.horizon_s);
  // With `turn`: ORCA's half-space of the straight problem at tau_c, the closest approach of
  // the track of `track_vel`, whose follower velocity x = D w (D = diag(k, k, 1)) maps back to
  // the command as (D (c - c_now) - u) . n >= 0.
  auto turned_plane = [&](const Vec3& r, const Vec3& vel, const Threat& t, double radius,
                          const Vec3& track_vel) {
    const TurnedEncounter e = Encounter(*turn, r, vel, t.turns, track_vel, radius, true);
    const Vec3 scaled(e.scale * own_vel.x(), e.scale * own_vel.y(), own_vel.z());
    const HalfSpace h = OrcaHalfSpace(e.r_m, scaled - e.threat_vel_mps, radius, p.horizon_s, step_s,
                                      Vec3::Zero(), t.responsibility);
    const Vec3 normal(e.scale * h.normal.x(), e.scale * h.normal.y(), h.normal.z());
    const Vec3 shift(h.point.x() / e.scale, h.point.y() / e.scale, h.point.z());
    return HalfSpace{velocity_now + shift, normal / Norm(normal)};
  };
  for (const Threat& t : threats) {
    const Vec3 r = to_frame(t.pos_ned_m - self.pos_ned_m);
    const double radius = t.radius_m + t.buffer_m;
    if (Norm(r) - t.radius_m > sensing_range_m) continue;
    ++out.sensed;
    const Vec3 vel = to_frame(t.vel_ned_mps);
    if (turning) {
      // The half-spaces only once a conflict is found (below).
      if (Encounter(*turn, r, vel, t.turns, own_vel, radius, false).conflict ||
          Encounter(*turn, r, vel, t.turns, wanted_vel, radius, false).conflict) {
        ++out.conflicts;
      }
      continue;
    }
    if (InConflict(r, vel - own_vel, radius, p.horizon_s) ||
        InConflict(r, vel - wanted_vel, radius, p.horizon_s)) {
      ++out.conflicts;
    }
    planes.push_back(OrcaHalfSpace(r, own_vel - vel, radius, p.horizon_s, step_s, velocity_now,
                                   t.responsibility));
  }
  if (out.conflicts == 0) return out;
  // With `turn`, every sensed threat's half-space at the closest approach of `track_vel`'s
  // track.
  auto turned_planes = [&](const Vec3& track_vel) {
    planes.clear();
    for (const Threat& t : threats) {
      const Vec3 r = to_frame(t.pos_ned_m - self.pos_ned_m);
      if (Norm(r) - t.radius_m > sensing_range_m) continue;
      planes.push_back(
          turned_plane(r, to_frame(t.vel_ned_mps), t, t.radius_m + t.buffer_m, track_vel));
    }
  };
  if (turning) turned_planes(own_vel);
  VelocityChoice choice = NearestVelocity(planes, preferred, box, planar, scratch);
  if (turning) {
    // The turned velocity obstacle is not a cone: its balls turn with tau. A second pass takes
    // each threat's straight problem where the chosen velocity's own track passes closest.
    turned_planes(leader_vel + choice.velocity);
    choice = NearestVelocity(planes, preferred, box, planar, scratch);
  }
  out.acted = true;
  out.feasible = choice.feasible;
  out.violation_mps = choice.violation_mps;
  command->forward_mps = choice.velocity.x();
  command->lateral_mps = choice.velocity.y();
  command->up_mps = planar ? 0.0 : -choice.velocity.z();
  return out;
}

}  // namespace wingman
