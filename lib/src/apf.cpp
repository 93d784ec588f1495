#include "wingman/apf.h"

#include <algorithm>
#include <cmath>

namespace wingman {
namespace {

/// |v|^2 as (x^2 + y^2) + z^2, the order Eigen 3.4 takes with SSE2 (a packet, then the tail;
/// without SIMD it sums x^2 + (y^2 + z^2)), written out so that recorded results keep their
/// bits and EvaluateFullField's lanes repeat it on every target.
double SquaredNorm(const Vec3& v) { return (v.x() * v.x() + v.y() * v.y()) + v.z() * v.z(); }

/// Distance from a NED point to a repulsor and its unit direction (d distance / d x, NED);
/// `active` false when the point is outside a no-fly zone's altitude band.
double DistanceTo(const Field& f, const Repulsor& r, const Vec3& x_ned, Vec3* unit, bool* active) {
  Vec3 delta = x_ned - r.centre_ned_m;
  *active = true;
  if (r.kind == RepulsorKind::kNoFlyZone) {
    const double alt = -x_ned.z();
    *active = alt >= r.floor_m && alt <= r.ceiling_m;
    delta.z() = 0.0;  // distance measured horizontally from the axis
  } else if (f.planar) {
    delta.z() = 0.0;
  }
  const double d = std::sqrt(SquaredNorm(delta));
  *unit = d > 0.0 ? Vec3(delta / d) : Vec3::Zero();
  return d;
}

/// origin + R x for a leader-frame point (its z taken as 0 in a planar field). The sums are
/// written out in the order Eigen 3.4's fixed-size product takes with SSE2 (rows 0 and 1 as
/// one packet, row 2 as a scalar reduction) so that recorded results keep their bits, and so
/// that EvaluateFullField can take the same order from tabulated products.
Vec3 ToNed(const Field& f, const Vec3& x_leader) {
  const Eigen::Matrix3d& r = f.rotation;
  const double a = x_leader.x(), b = x_leader.y(), c = f.planar ? 0.0 : x_leader.z();
  return {f.origin_ned_m.x() + ((r(0, 0) * a + r(0, 1) * b) + r(0, 2) * c),
          f.origin_ned_m.y() + ((r(1, 0) * a + r(1, 1) * b) + r(1, 2) * c),
          f.origin_ned_m.z() + (r(2, 0) * a + (r(2, 1) * b + r(2, 2) * c))};
}

}  // namespace

double RepulsivePotential(RepulsionLaw law, const RepulsionGains& g, double r0_m, double d_m,
                          double firas_min_distance_m) {
  if (d_m > r0_m) return 0.0;  // zero outside the repulsive radius
  if (law == RepulsionLaw::kDang) {
    // eq 15: U_r = 1/2 K_r1 ((r0 + K_r2) / (|d_obs| + K_r2) - 1)^2
    const double ratio = (r0_m + g.k_r2) / (d_m + g.k_r2) - 1.0;
    return 0.5 * g.k_r1 * ratio * ratio;
  }
  // eq 14 (FIRAS): U_r = 1/2 K_r (1/eta - 1/eta0)^2, eta clamped away from zero.
  const double eta = std::max(d_m, firas_min_distance_m);
  const double w = 1.0 / eta - 1.0 / r0_m;
  return 0.5 * g.k_r1 * w * w;
}

double RepulsivePotentialSlope(RepulsionLaw law, const RepulsionGains& g, double r0_m, double d_m,
                               double firas_min_distance_m) {
  if (d_m > r0_m) return 0.0;
  if (law == RepulsionLaw::kDang) {
    const double s = d_m + g.k_r2;
    const double ratio = (r0_m + g.k_r2) / s - 1.0;
    return -g.k_r1 * ratio * (r0_m + g.k_r2) / (s * s);
  }
  if (d_m < firas_min_distance_m) return 0.0;  // the clamped core is flat
  const double w = 1.0 / d_m - 1.0 / r0_m;
  return -g.k_r1 * w / (d_m * d_m);
}

PotentialParts PotentialAt(const Field& f, const Vec3& x_leader_m) {
  PotentialParts p;
  const Vec3 x = ToNed(f, x_leader_m);
  Vec3 e = f.goal_ned_m - x;
  if (f.planar) e.z() = 0.0;
  p.attraction = 0.5 * f.k_a * SquaredNorm(e);  // eq 13
  for (const Repulsor& r : f.repulsors) {
    Vec3 unit;
    bool active;
    const double d = DistanceTo(f, r, x, &unit, &active);
    if (!active) continue;
    const double u = RepulsivePotential(f.law, r.gains, r.r0_m, d, f.firas_min_distance_m);
    switch (r.kind) {
      case RepulsorKind::kLeader:
      case RepulsorKind::kFollower:
        p.vehicles += u;
        break;
      case RepulsorKind::kObstacle:
        p.obstacles += u;
        break;
      case RepulsorKind::kNoFlyZone:
        p.no_fly += u;
        break;
    }
  }
  return p;
}

Vec3 AnalyticGradient(const Field& f, const Vec3& x_leader_m) {
  const Vec3 x = ToNed(f, x_leader_m);
  Vec3 grad = f.k_a * (x - f.goal_ned_m);
  if (f.planar) grad.z() = 0.0;
  for (const Repulsor& r : f.repulsors) {
    Vec3 unit;
    bool active;
    const double d = DistanceTo(f, r, x, &unit, &active);
    if (!active || d == 0.0) continue;  // zero distance: minimum-norm subgradient, 0
    grad += RepulsivePotentialSlope(f.law, r.gains, r.r0_m, d, f.firas_min_distance_m) * unit;
  }
  Vec3 g_leader = f.rotation.transpose() * grad;
  if (f.planar) g_leader.z() = 0.0;
  return g_leader;
}

GridSize SizeOf(const GridSpec& g) {
  auto count = [&](double half) {
    return 2 * static_cast<int>(std::lround(half / g.spacing_m)) + 1;
  };
  return {count(g.half_extent_xy_m), count(g.half_extent_xy_m),
          g.planar ? 1 : count(g.half_extent_z_m)};
}

Vec3 GridPoint(const GridSpec& g, const GridSize& n, int i, int j, int k) {
  return {(i - (n.nx - 1) / 2) * g.spacing_m, (j - (n.ny - 1) / 2) * g.spacing_m,
          (k - (n.nz - 1) / 2) * g.spacing_m};
}

Eigen::Vector3i NearestIndex(const GridSpec& g, const GridSize& n, const Vec3& x) {
  auto idx = [&](double v, int count) {
    const long i = std::lround(v / g.spacing_m) + (count - 1) / 2;
    return static_cast<int>(std::clamp<long>(i, 0, count - 1));
  };
  return {idx(x.x(), n.nx), idx(x.y(), n.ny), g.planar ? 0 : idx(x.z(), n.nz)};
}

FullField EvaluateFullField(const Field& f, const GridSpec& g) {
  FullField out;
  out.size = SizeOf(g);
  out.total.resize(out.size.Count());
  out.parts.resize(out.size.Count());
  for (int k = 0; k < out.size.nz; ++k) {
    for (int j = 0; j < out.size.ny; ++j) {
      for (int i = 0; i < out.size.nx; ++i) {
        const long at = out.Index(i, j, k);
        out.parts[at] = PotentialAt(f, GridPoint(g, out.size, i, j, k));
        out.total[at] = out.parts[at].Total();
      }
    }
  }
  return out;
}

namespace {

/// MATLAB `gradient` along one axis from a potential lookup u(offset) at offsets -1, 0, +1.
template <class U>
double Difference(int at, int count, double h, U&& u) {
  if (count < 2) return 0.0;
  if (at == 0) return (u(1) - u(0)) / h;
  if (at == count - 1) return (u(0) - u(-1)) / h;
  return (u(1) - u(-1)) / (2.0 * h);
}

}  // namespace

Vec3 GridGradient(const FullField& full, const GridSpec& g, const Eigen::Vector3i& a) {
  const GridSize& n = full.size;
  const double h = g.spacing_m;
  return {Difference(a.x(), n.nx, h,
                     [&](int o) { return full.total[full.Index(a.x() + o, a.y(), a.z())]; }),
          Difference(a.y(), n.ny, h,
                     [&](int o) { return full.total[full.Index(a.x(), a.y() + o, a.z())]; }),
          Difference(a.z(), n.nz, h,
                     [&](int o) { return full.total[full.Index(a.x(), a.y(), a.z() + o)]; })};
}

Vec3 StencilGradient(const Field& f, const GridSpec& g, const Eigen::Vector3i& a) {
  const GridSize n = SizeOf(g);
  const double h = g.spacing_m;
  auto u = [&](int i, int j, int k) { return PotentialAt(f, GridPoint(g, n, i, j, k)).Total(); };
  return {Difference(a.x(), n.nx, h, [&](int o) { return u(a.x() + o, a.y(), a.z()); }),
          Difference(a.y(), n.ny, h, [&](int o) { return u(a.x(), a.y() + o, a.z()); }),
          Difference(a.z(), n.nz, h, [&](int o) { return u(a.x(), a.y(), a.z() + o); })};
}

double RepulsiveRadius(const RadiusLaw& law, double r_min_m, double r_max_m, double speed_mps) {
  // eq 20: R_rep = R_max (R_min / R_max)^((V - V_high) / (V_low - V_high)), V within the band.
  const double v = Clamp(speed_mps, law.speed_low_mps, law.speed_high_mps);
  const double exponent = (v - law.speed_high_mps) / (law.speed_low_mps - law.speed_high_mps);
  return r_max_m * std::pow(r_min_m / r_max_m, exponent);
}

double RMax(const RadiusLaw& law, bool leader, double min_figure_dist_m) {
  // eq 21: R_max,L = max(25, min(50, minfiguredist)); R_max,F = max(20, min(40, ...)).
  return leader ? std::max(law.r_min_leader_m, std::min(law.r_max_leader_cap_m, min_figure_dist_m))
                : std::max(law.r_min_follower_m,
                           std::min(law.r_max_follower_cap_m, min_figure_dist_m));
}

Eigen::Matrix3d LeaderRotation(double psi, double theta, double phi, bool attitude) {
  const Eigen::Matrix3d rz = Eigen::AngleAxisd(psi, Vec3::UnitZ()).toRotationMatrix();
  if (!attitude) return rz;
  return rz * Eigen::AngleAxisd(theta, Vec3::UnitY()).toRotationMatrix() *
         Eigen::AngleAxisd(phi, Vec3::UnitX()).toRotationMatrix();
}

ApfCommand SolveApf(const Field& f, const GridSpec& g, GradientSolver solver,
                    const VelocityCommandGains& v, const Vec3& follower_pos_ned_m,
                    double follower_heading_rad) {
  ApfCommand c;
  Vec3 x = f.rotation.transpose() * (follower_pos_ned_m - f.origin_ned_m);
  if (f.planar) x.z() = 0.0;
  Vec3 grad;
  if (solver == GradientSolver::kAnalytic) {
    grad = AnalyticGradient(f, x);
  } else {
    const GridSize n = SizeOf(g);
    c.grid_index = NearestIndex(g, n, x);
    grad = solver == GradientSolver::kStencil
               ? StencilGradient(f, g, c.grid_index)
               : GridGradient(EvaluateFullField(f, g), g, c.grid_index);
  }
  c.force_leader = -grad;
  // |F| floored at 1e-6 to avoid NaN (Sect. VII.B); dL the unit descent direction.
  const double magnitude = std::max(c.force_leader.norm(), 1e-6);
  const Vec3 d_leader = c.force_leader / magnitude;
  // eq 22: into the follower frame (leader frame -> NED -> follower heading frame).
  const Eigen::Matrix3d to_follower =
      LeaderRotation(follower_heading_rad, 0, 0, false).transpose() * f.rotation;
  c.direction_follower = to_follower * d_leader;
  const Vec3 force_follower = magnitude * c.direction_follower;
  // eq 23: f_Vclear = min(5, 0.15 |F1|) d1, l_Vclear = min(6, 0.20 |F2|) d2; h_Vclear in 3D.
  const Vec3& d = c.direction_follower;
  c.forward_mps = std::min(v.cap_mps.x(), v.gain.x() * std::abs(force_follower.x())) * d.x();
  c.lateral_mps = std::min(v.cap_mps.y(), v.gain.y() * std::abs(force_follower.y())) * d.y();
  c.up_mps =
      f.planar ? 0.0 : -std::min(v.cap_mps.z(), v.gain.z() * std::abs(force_follower.z())) * d.z();
  return c;
}

}  // namespace wingman
