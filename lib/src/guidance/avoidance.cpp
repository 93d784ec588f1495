#include "wingman/avoidance.h"

#include <algorithm>
#include <cmath>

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

}  // namespace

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
  std::vector<HalfSpace>& planes = scratch->input;
  planes.clear();
  for (const Threat& t : threats) {
    const Vec3 r = to_frame(t.pos_ned_m - self.pos_ned_m);
    const double radius = t.radius_m + t.buffer_m;
    if (Norm(r) - t.radius_m > sensing_range_m) continue;
    ++out.sensed;
    const Vec3 vel = to_frame(t.vel_ned_mps);
    if (InConflict(r, vel - own_vel, radius, p.horizon_s) ||
        InConflict(r, vel - wanted_vel, radius, p.horizon_s)) {
      ++out.conflicts;
    }
    planes.push_back(OrcaHalfSpace(r, own_vel - vel, radius, p.horizon_s, step_s, velocity_now,
                                   t.responsibility));
  }
  if (out.conflicts == 0) return out;
  const VelocityChoice choice =
      NearestVelocity(planes, preferred, v.cap_mps * p.cap_scale, planar, scratch);
  out.acted = true;
  out.feasible = choice.feasible;
  out.violation_mps = choice.violation_mps;
  command->forward_mps = choice.velocity.x();
  command->lateral_mps = choice.velocity.y();
  command->up_mps = planar ? 0.0 : -choice.velocity.z();
  return out;
}

}  // namespace wingman
