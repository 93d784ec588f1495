#include "wingman/apf.h"

#include <algorithm>
#include <cmath>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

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

namespace {

// The full grid, vectorised across the points of a grid row (fixed j, k; x fastest) and with
// the repulsors in the outer loop. Every point gets exactly the IEEE operations, in the same
// order, that PotentialAt performs for it, so the values are bitwise those of the stencil:
// only operations that do not depend on the point are hoisted (each one IEEE operation on the
// same operands), lanes do the same correctly rounded add, sub, mul, div and sqrt as scalar
// code, and a point outside a repulsor's radius or altitude band adds +0.0, which leaves the
// (never -0.0) sum unchanged just as PotentialAt's skip does. Lanes are SSE2 (baseline
// x86-64) pairs with a scalar tail; other targets run the scalar lanes only.

struct ScalarLanes {
  using T = double;
  using Mask = bool;
  static T Load(const double* p) { return *p; }
  static void Store(double* p, T v) { *p = v; }
  static T Set(double v) { return v; }
  static T Add(T a, T b) { return a + b; }
  static T Sub(T a, T b) { return a - b; }
  static T Mul(T a, T b) { return a * b; }
  static T Div(T a, T b) { return a / b; }
  static T Sqrt(T a) { return std::sqrt(a); }
  static T MaxOf(T lo, T v) { return std::max(v, lo); }  // std::max(d, lo): v unless v < lo
  static Mask Greater(T a, T b) { return a > b; }
  static Mask GreaterEqual(T a, T b) { return a >= b; }
  static Mask LessEqual(T a, T b) { return a <= b; }
  static Mask And(Mask a, Mask b) { return a && b; }
  static T KeepUnless(Mask m, T v) { return m ? 0.0 : v; }
  static T KeepIf(Mask m, T v) { return m ? v : 0.0; }
};

#if defined(__SSE2__)
struct Sse2Lanes {
  using T = __m128d;
  using Mask = __m128d;
  static constexpr int kWidth = 2;
  static T Load(const double* p) { return _mm_loadu_pd(p); }
  static void Store(double* p, T v) { _mm_storeu_pd(p, v); }
  static T Set(double v) { return _mm_set1_pd(v); }
  static T Add(T a, T b) { return _mm_add_pd(a, b); }
  static T Sub(T a, T b) { return _mm_sub_pd(a, b); }
  static T Mul(T a, T b) { return _mm_mul_pd(a, b); }
  static T Div(T a, T b) { return _mm_div_pd(a, b); }
  static T Sqrt(T a) { return _mm_sqrt_pd(a); }
  // maxpd(lo, v) is lo > v ? lo : v, which is std::max(v, lo) for NaN and signed zeros too.
  static T MaxOf(T lo, T v) { return _mm_max_pd(lo, v); }
  static Mask Greater(T a, T b) { return _mm_cmpgt_pd(a, b); }
  static Mask GreaterEqual(T a, T b) { return _mm_cmpge_pd(a, b); }
  static Mask LessEqual(T a, T b) { return _mm_cmple_pd(a, b); }
  static Mask And(Mask a, Mask b) { return _mm_and_pd(a, b); }
  static T KeepUnless(Mask m, T v) { return _mm_andnot_pd(m, v); }
  static T KeepIf(Mask m, T v) { return _mm_and_pd(m, v); }
};
#endif

/// Calls body(lanes, i) for i in [begin, end): SIMD pairs where available, then scalar.
template <class Body>
void ForLanes(int begin, int end, Body&& body) {
  int i = begin;
#if defined(__SSE2__)
  for (; i + Sse2Lanes::kWidth <= end; i += Sse2Lanes::kWidth) body(Sse2Lanes{}, i);
#endif
  for (; i < end; ++i) body(ScalarLanes{}, i);
}

/// A repulsor with the point-independent parts of DistanceTo and RepulsivePotential hoisted.
struct RowRepulsor {
  const Repulsor* source;
  bool horizontal;  ///< distance in the horizontal plane (no-fly zone, or a planar field)
  bool banded;      ///< a no-fly zone: active between floor and ceiling
  double r0_plus_k2, half_k1, inv_r0;
  int sum;  ///< which of the row's sums: 0 vehicles, 1 obstacles, 2 no-fly zones
};

/// One row's repulsion from one repulsor over the points [begin, end): sum += U_r (eq 15 or
/// eq 14) where PotentialAt would add it, +0.0 elsewhere.
void AddRepulsion(const RowRepulsor& rr, bool dang, double firas_min_distance_m, const double* x,
                  const double* y, const double* z, double* sum, int begin, int end) {
  const Repulsor& r = *rr.source;
  const double cx = r.centre_ned_m.x(), cy = r.centre_ned_m.y(), cz = r.centre_ned_m.z();
  const double r0 = r.r0_m, k2 = r.gains.k_r2, r0_plus_k2 = rr.r0_plus_k2, half_k1 = rr.half_k1,
               inv_r0 = rr.inv_r0, floor_m = r.floor_m, ceiling_m = r.ceiling_m;
  const bool horizontal = rr.horizontal, banded = rr.banded;
  ForLanes(begin, end, [&](auto v, int i) {
    using V = decltype(v);
    const auto dx = V::Sub(V::Load(x + i), V::Set(cx));
    const auto dy = V::Sub(V::Load(y + i), V::Set(cy));
    auto s = V::Add(V::Mul(dx, dx), V::Mul(dy, dy));
    if (!horizontal) {  // horizontal: DistanceTo's + 0 * 0 leaves the non-negative s as it is
      const auto dz = V::Sub(V::Load(z + i), V::Set(cz));
      s = V::Add(s, V::Mul(dz, dz));
    }
    const auto d = V::Sqrt(s);
    typename V::T u;
    if (dang) {
      const auto ratio = V::Sub(V::Div(V::Set(r0_plus_k2), V::Add(d, V::Set(k2))), V::Set(1.0));
      u = V::Mul(V::Mul(V::Set(half_k1), ratio), ratio);
    } else {
      const auto eta = V::MaxOf(V::Set(firas_min_distance_m), d);
      const auto w = V::Sub(V::Div(V::Set(1.0), eta), V::Set(inv_r0));
      u = V::Mul(V::Mul(V::Set(half_k1), w), w);
    }
    u = V::KeepUnless(V::Greater(d, V::Set(r0)), u);  // zero outside the repulsive radius
    if (banded) {
      const auto alt = V::Sub(V::Set(0.0), V::Load(z + i));
      u = V::KeepIf(
          V::And(V::GreaterEqual(alt, V::Set(floor_m)), V::LessEqual(alt, V::Set(ceiling_m))), u);
    }
    V::Store(sum + i, V::Add(V::Load(sum + i), u));
  });
}

/// The points [begin, end) of a grid row that can lie within a repulsor's radius. The row is
/// the line p + a R e_x (a = the grid's x coordinate); every point outside the span is
/// farther from the repulsor than r0 + margin / 2 with margin 1e-6 of the problem's scale
/// (plus one grid step each side), which dwarfs the rounding of the distance as the point
/// loop computes it (about 1e-15 of that scale), so PotentialAt would add nothing there. The
/// whole row when nothing so clear can be said (non-finite or degenerate geometry).
std::pair<int, int> RowSpan(const Field& f, const GridSpec& g, const GridSize& n,
                            const RowRepulsor& rr, const Vec3& p_row, double scale) {
  const std::pair<int, int> all{0, n.nx};
  const Repulsor& r = *rr.source;
  Vec3 w = p_row - r.centre_ned_m;
  Vec3 v = f.rotation.col(0);
  if (rr.horizontal) w.z() = v.z() = 0.0;
  const double vv = v.squaredNorm();
  const double margin = 1e-6 * scale;
  if (!(vv >= 1e-2) || !(r.r0_m > margin) || !(g.spacing_m > 0.0) || !w.allFinite()) return all;
  const double a_star = -w.dot(v) / vv;  // the closest point of the line
  const double perp2 = (w + a_star * v).squaredNorm();
  const double reach = r.r0_m + margin;
  if (!std::isfinite(perp2) || !std::isfinite(reach)) return all;
  if (perp2 > reach * reach) return {0, 0};
  const double half_width = std::sqrt((reach * reach - perp2) / vv);
  const double centre = static_cast<double>((n.nx - 1) / 2);
  const double lo = std::floor((a_star - half_width) / g.spacing_m) + centre - 1.0;
  const double hi = std::ceil((a_star + half_width) / g.spacing_m) + centre + 1.0;
  if (!std::isfinite(lo) || !std::isfinite(hi)) return all;
  const int begin = static_cast<int>(std::clamp(lo, 0.0, static_cast<double>(n.nx)));
  const int end = static_cast<int>(std::clamp(hi + 1.0, 0.0, static_cast<double>(n.nx)));
  return {begin, std::max(begin, end)};
}

}  // namespace

FullField EvaluateFullField(const Field& f, const GridSpec& g, bool with_parts) {
  FullField out;
  out.size = SizeOf(g);
  const GridSize& n = out.size;
  out.total.reserve(n.Count());
  if (with_parts) out.parts.reserve(n.Count());
  const Eigen::Matrix3d& rot = f.rotation;

  // ToNed: x = origin + R [a, b, c] with (a, b, c) = GridPoint (c = 0 for a planar field).
  // Each product R(m, axis) * coordinate is the same multiplication for every point on its
  // axis value, so it is tabulated: prod[axis][m][q].
  std::vector<double> prod[3][3];
  const int counts[3] = {n.nx, n.ny, n.nz};
  for (int axis = 0; axis < 3; ++axis) {
    for (int m = 0; m < 3; ++m) prod[axis][m].resize(counts[axis]);
    for (int q = 0; q < counts[axis]; ++q) {
      Vec3 x_leader = GridPoint(g, n, q, q, q);
      if (f.planar) x_leader.z() = 0.0;
      for (int m = 0; m < 3; ++m) prod[axis][m][q] = rot(m, axis) * x_leader[axis];
    }
  }

  std::vector<RowRepulsor> reps;
  reps.reserve(f.repulsors.size());
  // The scale of the problem for RowSpan's margin: every length that enters a distance.
  double scale = 1.0 + f.origin_ned_m.cwiseAbs().maxCoeff() + g.half_extent_xy_m +
                 g.half_extent_z_m + std::abs(g.spacing_m);
  for (const Repulsor& r : f.repulsors) {
    const bool nfz = r.kind == RepulsorKind::kNoFlyZone;
    const int sum = r.kind == RepulsorKind::kObstacle ? 1 : nfz ? 2 : 0;
    reps.push_back(
        {&r, nfz || f.planar, nfz, r.r0_m + r.gains.k_r2, 0.5 * r.gains.k_r1, 1.0 / r.r0_m, sum});
    scale += r.centre_ned_m.cwiseAbs().maxCoeff() + std::abs(r.r0_m);
  }
  const bool dang = f.law == RepulsionLaw::kDang;
  const double half_ka = 0.5 * f.k_a;
  const Vec3 goal = f.goal_ned_m;

  // One row (fixed j, k) at a time: NED coordinates, the four sums, the total.
  std::vector<double> x(n.nx), y(n.nx), z(n.nx), attraction(n.nx), total(n.nx);
  std::vector<double> sums[3] = {std::vector<double>(n.nx), std::vector<double>(n.nx),
                                 std::vector<double>(n.nx)};
  std::vector<PotentialParts> parts(with_parts ? n.nx : 0);
  for (int k = 0; k < n.nz; ++k) {
    for (int j = 0; j < n.ny; ++j) {
      // ToNed's order: o + ((R(m,0) a + R(m,1) b) + R(m,2) c) for north and east,
      // o + (R(2,0) a + (R(2,1) b + R(2,2) c)) for down; then eq 13, 0.5 K_a |goal - x|^2
      // with the z term dropped when planar.
      const double b_x = prod[1][0][j], c_x = prod[2][0][k], b_y = prod[1][1][j],
                   c_y = prod[2][1][k], bc_z = prod[1][2][j] + prod[2][2][k];
      ForLanes(0, n.nx, [&](auto v, int i) {
        using V = decltype(v);
        const auto xi = V::Add(V::Set(f.origin_ned_m.x()),
                               V::Add(V::Add(V::Load(&prod[0][0][i]), V::Set(b_x)), V::Set(c_x)));
        const auto yi = V::Add(V::Set(f.origin_ned_m.y()),
                               V::Add(V::Add(V::Load(&prod[0][1][i]), V::Set(b_y)), V::Set(c_y)));
        const auto zi =
            V::Add(V::Set(f.origin_ned_m.z()), V::Add(V::Load(&prod[0][2][i]), V::Set(bc_z)));
        V::Store(&x[i], xi);
        V::Store(&y[i], yi);
        V::Store(&z[i], zi);
        const auto ex = V::Sub(V::Set(goal.x()), xi), ey = V::Sub(V::Set(goal.y()), yi);
        const auto ez = f.planar ? V::Set(0.0) : V::Sub(V::Set(goal.z()), zi);
        const auto sq = V::Add(V::Add(V::Mul(ex, ex), V::Mul(ey, ey)), V::Mul(ez, ez));
        V::Store(&attraction[i], V::Mul(V::Set(half_ka), sq));
        for (std::vector<double>& s : sums) V::Store(&s[i], V::Set(0.0));
      });
      // Repulsion, in PotentialAt's order, only where it can be non-zero.
      const Vec3 p_row(f.origin_ned_m.x() + (b_x + c_x), f.origin_ned_m.y() + (b_y + c_y),
                       f.origin_ned_m.z() + bc_z);
      for (const RowRepulsor& r : reps) {
        const auto [begin, end] = RowSpan(f, g, n, r, p_row, scale);
        AddRepulsion(r, dang, f.firas_min_distance_m, x.data(), y.data(), z.data(),
                     sums[r.sum].data(), begin, end);
      }
      // PotentialParts::Total: ((attraction + vehicles) + obstacles) + no_fly.
      ForLanes(0, n.nx, [&](auto v, int i) {
        using V = decltype(v);
        V::Store(&total[i], V::Add(V::Add(V::Add(V::Load(&attraction[i]), V::Load(&sums[0][i])),
                                          V::Load(&sums[1][i])),
                                   V::Load(&sums[2][i])));
      });
      out.total.insert(out.total.end(), total.begin(), total.end());
      if (with_parts) {
        for (int i = 0; i < n.nx; ++i) {
          parts[i] = {attraction[i], sums[0][i], sums[1][i], sums[2][i]};
        }
        out.parts.insert(out.parts.end(), parts.begin(), parts.end());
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
  return r_max_m * math::Pow(r_min_m / r_max_m, exponent);
}

double ClosingSpeedRadius(double r_static_m, double r_body_m, const Vec3& dp_m, const Vec3& dv_mps,
                          double t_contact_s, bool planar) {
  if (!(t_contact_s > 0.0)) return r_static_m;
  Vec3 p = dp_m, v = dv_mps;
  if (planar) p.z() = v.z() = 0.0;
  const double d = p.norm();
  if (!(d > 0.0)) return r_static_m;
  const double closing = std::max(0.0, -p.dot(v) / d);  // the rate at which d decreases
  return std::max(r_static_m, r_body_m + closing * t_contact_s);
}

double RMax(const RadiusLaw& law, bool leader, double min_figure_dist_m) {
  // eq 21: R_max,L = max(25, min(50, minfiguredist)); R_max,F = max(20, min(40, ...)).
  return leader ? std::max(law.r_min_leader_m, std::min(law.r_max_leader_cap_m, min_figure_dist_m))
                : std::max(law.r_min_follower_m,
                           std::min(law.r_max_follower_cap_m, min_figure_dist_m));
}

void LeaderFrameSinCos(double psi, double theta, double phi, bool attitude, double* sc) {
  // Eigen's AngleAxis would call libm's sincos, outside wingman/math.h.
  math::SinCos(psi, &sc[0], &sc[1]);
  if (attitude) {
    math::SinCos(theta, &sc[2], &sc[3]);
    math::SinCos(phi, &sc[4], &sc[5]);
  }
}

void SetLeaderRotation(double psi, double theta, double phi, bool attitude, Eigen::Matrix3d* r) {
  double sc[6];
  LeaderFrameSinCos(psi, theta, phi, attitude, sc);
  SetLeaderRotationFrom(sc, attitude, r);
}

void SetLeaderRotationFrom(const double* sc, bool attitude, Eigen::Matrix3d* r) {
  // R = Rz(psi) Ry(theta) Rx(phi), the elementary rotations written out.
  double s = sc[0], c = sc[1];
  if (!attitude) {
    *r << c, -s, 0, s, c, 0, 0, 0, 1;
    return;
  }
  Eigen::Matrix3d rz;
  rz << c, -s, 0, s, c, 0, 0, 0, 1;
  s = sc[2], c = sc[3];
  Eigen::Matrix3d ry;
  ry << c, 0, s, 0, 1, 0, -s, 0, c;
  s = sc[4], c = sc[5];
  Eigen::Matrix3d rx;
  rx << 1, 0, 0, 0, c, -s, 0, s, c;
  *r = rz * ry * rx;
}

Eigen::Matrix3d LeaderRotation(double psi, double theta, double phi, bool attitude) {
  Eigen::Matrix3d r;
  SetLeaderRotation(psi, theta, phi, attitude, &r);
  return r;
}

bool AnyRepulsionActive(const Field& f, const Vec3& x_ned_m, bool aircraft) {
  for (const Repulsor& r : f.repulsors) {
    if (!aircraft && (r.kind == RepulsorKind::kLeader || r.kind == RepulsorKind::kFollower)) {
      continue;
    }
    Vec3 unit;
    bool active;
    const double d = DistanceTo(f, r, x_ned_m, &unit, &active);
    if (active && d < r.r0_m) return true;
  }
  return false;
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
               : GridGradient(EvaluateFullField(f, g, false), g, c.grid_index);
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
  Vec3 cap = v.cap_mps;
  // Law variant (off at 1): avoidance allowed past the caps while a repulsion acts.
  if (v.avoidance_cap_scale != 1.0 &&
      AnyRepulsionActive(f, ToNed(f, x), v.avoidance_cap_aircraft)) {
    cap *= v.avoidance_cap_scale;
  }
  c.forward_mps = std::min(cap.x(), v.gain.x() * std::abs(force_follower.x())) * d.x();
  c.lateral_mps = std::min(cap.y(), v.gain.y() * std::abs(force_follower.y())) * d.y();
  c.up_mps = f.planar ? 0.0 : -std::min(cap.z(), v.gain.z() * std::abs(force_follower.z())) * d.z();
  return c;
}

}  // namespace wingman
