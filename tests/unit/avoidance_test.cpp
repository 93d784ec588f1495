// Predictive avoidance (wingman/avoidance.h): the closest point of approach and the conflict
// test, ORCA's half-space, and the velocity-space solver against brute force.

#include "wingman/avoidance.h"

#include <gtest/gtest.h>

#include <Eigen/Dense>

#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <vector>

#include "wingman/random.h"

namespace wingman {
namespace {

TEST(Cpa, TimeAndMissDistanceOfConstantVelocityTracks) {
  // Dead ahead, closing at 10 m/s: contact in 10 s.
  ClosestApproach c = Cpa({100, 0, 0}, {-10, 0, 0});
  EXPECT_DOUBLE_EQ(c.t_s, 10.0);
  EXPECT_DOUBLE_EQ(c.miss_m, 0.0);
  // 30 m abeam of the track.
  c = Cpa({100, 30, 0}, {-10, 0, 0});
  EXPECT_DOUBLE_EQ(c.t_s, 10.0);
  EXPECT_DOUBLE_EQ(c.miss_m, 30.0);
  // Oblique: r = (60, 80, 0), v = (-6, -8, 0) * 2 / 10 ... t* = |r| / |v| = 100 / 2.
  c = Cpa({60, 80, 0}, {-1.2, -1.6, 0});
  EXPECT_NEAR(c.t_s, 50.0, 1e-12);
  EXPECT_NEAR(c.miss_m, 0.0, 1e-9);
  // Separating: the closest point is behind.
  c = Cpa({100, 30, 0}, {10, 0, 0});
  EXPECT_DOUBLE_EQ(c.t_s, -10.0);
  // No relative motion: now is the closest point.
  c = Cpa({3, 4, 12}, Vec3::Zero());
  EXPECT_EQ(c.t_s, 0.0);
  EXPECT_DOUBLE_EQ(c.miss_m, 13.0);
}

TEST(InConflict, IsTheWellClearViolationWithinTheHorizon) {
  const Vec3 r(100, 30, 0), v(-10, 0, 0);
  // d* = 30 within a 40 m radius; the track enters it at 10 - sqrt(40^2 - 30^2) / 10 = 7.35 s.
  EXPECT_TRUE(InConflict(r, v, 40, 8));
  EXPECT_FALSE(InConflict(r, v, 40, 7));
  EXPECT_FALSE(InConflict(r, v, 25, 60));   // passes clear
  EXPECT_FALSE(InConflict(r, -v, 40, 60));  // separating
  // The closest point beyond the horizon, the entry within it: a conflict (DAIDALUS's interval).
  EXPECT_TRUE(InConflict({100, 0, 0}, {-10, 0, 0}, 50, 6));
  // Already inside: a conflict while closing, none while separating or still.
  EXPECT_TRUE(InConflict({10, 0, 0}, {-1, 0, 0}, 20, 1));
  EXPECT_FALSE(InConflict({10, 0, 0}, {1, 0, 0}, 20, 1));
  EXPECT_FALSE(InConflict({10, 0, 0}, Vec3::Zero(), 20, 1));
}

/// Is relative velocity w (the follower's, relative to the threat) in the velocity obstacle of
/// a threat at p with radius R truncated at tau: within R at some t in (0, tau]?
bool InVo(const Vec3& p, const Vec3& w, double radius, double tau) {
  return InConflict(p, -w, radius, tau);
}

Vec3 RandomVec(RandomStream* r, double scale, bool planar) {
  const double x = scale * (2 * r->Uniform() - 1), y = scale * (2 * r->Uniform() - 1);
  const double z = planar ? 0.0 : scale * (2 * r->Uniform() - 1);
  return {x, y, z};
}

TEST(OrcaHalfSpace, IsTangentToTheVelocityObstacleAtItsNearestPoint) {
  RandomStream rng(11, 0, 0);
  int inside = 0, outside = 0;
  for (int k = 0; k < 4000; ++k) {
    const bool planar = k % 2 == 0;
    const Vec3 p = RandomVec(&rng, 200, planar);
    const double radius = 10 + 40 * rng.Uniform();
    if (p.norm() < radius + 1) continue;
    const double tau = 2 + 10 * rng.Uniform();
    // Half of them aimed at the threat, to reach it before, about or after the horizon.
    Vec3 w = RandomVec(&rng, k % 4 < 2 ? 20 : 3, planar);
    if (k % 4 >= 2) w += p / (tau * (0.3 + 2 * rng.Uniform()));
    // With full responsibility and the velocity itself as the decision variable, the plane's
    // point is the nearest point of the obstacle's boundary.
    const HalfSpace h = OrcaHalfSpace(p, w, radius, tau, 1.0, w, 1.0);
    ASSERT_NEAR(h.normal.norm(), 1.0, 1e-12);
    if (planar) {
      ASSERT_EQ(h.normal.z(), 0.0);
    }
    (InVo(p, w, radius, tau) ? inside : outside)++;
    // Just outside the boundary along the normal: clear; just inside: in conflict.
    const double eps = 1e-6 * (1 + w.norm());
    EXPECT_FALSE(InVo(p, h.point + eps * h.normal, radius, tau)) << k;
    EXPECT_TRUE(InVo(p, h.point - eps * h.normal, radius, tau)) << k;
    // The obstacle is convex: every velocity of the half-space is clear.
    for (int j = 0; j < 20; ++j) {
      Vec3 q = h.point + RandomVec(&rng, 30, planar);
      const double below = (q - h.point).dot(h.normal);
      if (below < 0) q -= 2 * below * h.normal;  // reflected into the half-space
      EXPECT_FALSE(InVo(p, q + 1e-9 * h.normal, radius, tau)) << k << " " << j;
    }
  }
  EXPECT_GT(inside, 200);  // both cases were exercised
  EXPECT_GT(outside, 200);
}

TEST(OrcaHalfSpace, HalfTheAvoidanceAgainstAFollowerAndOutOfAContactInOneStep) {
  const Vec3 p(100, 0, 0), w(10, 0, 0), now(1, 2, 0);
  const HalfSpace full = OrcaHalfSpace(p, w, 20, 20, 1.0, now, 1.0);
  const HalfSpace half = OrcaHalfSpace(p, w, 20, 20, 1.0, now, 0.5);
  EXPECT_EQ(full.normal, half.normal);
  EXPECT_NEAR((full.point - now).norm(), 2 * (half.point - now).norm(), 1e-12);
  EXPECT_GT((full.point - now).dot(full.normal), 0.0);  // it must turn away
  // Dead ahead on the axis: the side taken is the right one.
  EXPECT_GT(full.normal.y(), 0.0);
  // Within the radius: leave it in the step, straight away from the threat when still.
  const HalfSpace in = OrcaHalfSpace({5, 0, 0}, Vec3::Zero(), 20, 20, 1.0, Vec3::Zero(), 1.0);
  EXPECT_NEAR(in.normal.x(), -1.0, 1e-12);
  EXPECT_NEAR((in.point - Vec3(-15, 0, 0)).norm(), 0.0, 1e-12);
}

// ---- the velocity-space solver ---------------------------------------------------------

double MaxViolation(const std::vector<HalfSpace>& h, const Vec3& x) {
  double worst = -std::numeric_limits<double>::infinity();
  for (const HalfSpace& s : h) worst = std::max(worst, (s.point - x).dot(s.normal));
  return worst;
}

bool InBox(const Vec3& x, const Vec3& cap, bool planar, double tol) {
  return std::abs(x.x()) <= cap.x() + tol && std::abs(x.y()) <= cap.y() + tol &&
         (planar ? x.z() == 0.0 : std::abs(x.z()) <= cap.z() + tol);
}

/// The projection of `target` onto the feasible set by enumeration of active sets: every set
/// of at most d constraints (box faces and half-spaces) taken as equalities, the projection onto
/// their intersection, kept when feasible; the nearest wins. Infinity when none is feasible.
Vec3 BruteNearest(const std::vector<HalfSpace>& hs, const Vec3& target, const Vec3& cap,
                  bool planar, bool* found) {
  std::vector<HalfSpace> all = hs;
  const int d = planar ? 2 : 3;
  for (int k = 0; k < d; ++k) {
    all.push_back({cap[k] * Vec3::Unit(k), -Vec3::Unit(k)});
    all.push_back({-cap[k] * Vec3::Unit(k), Vec3::Unit(k)});
  }
  if (planar) all.push_back({Vec3::Zero(), Vec3::UnitZ()});  // z = 0 as an equality, always
  const int m = static_cast<int>(all.size());
  const int ground = planar ? m - 1 : -1;
  *found = false;
  Vec3 best = Vec3::Zero();
  double best_d = std::numeric_limits<double>::infinity();
  auto consider = [&](const std::vector<int>& active) {
    std::vector<int> a = active;
    if (planar) a.push_back(ground);
    Eigen::MatrixXd n(a.size(), 3);
    Eigen::VectorXd b(a.size());
    for (std::size_t i = 0; i < a.size(); ++i) {
      n.row(i) = all[a[i]].normal.transpose();
      b(i) = all[a[i]].normal.dot(all[a[i]].point);
    }
    // x = target + N^T y with N x = b (minimum-norm correction).
    const Eigen::MatrixXd g = n * n.transpose();
    if (std::abs(g.determinant()) < 1e-12) return;
    const Eigen::VectorXd y = g.ldlt().solve(b - n * target);
    const Vec3 x = target + n.transpose() * y;
    for (int i = 0; i < m; ++i) {
      if (i == ground) continue;
      if ((all[i].point - x).dot(all[i].normal) > 1e-9) return;
    }
    if (planar && std::abs(x.z()) > 1e-9) return;
    const double dist = (x - target).norm();
    if (dist < best_d) {
      best_d = dist;
      best = x;
      *found = true;
    }
  };
  const int limit = ground >= 0 ? m - 1 : m;
  consider({});
  for (int i = 0; i < limit; ++i) {
    consider({i});
    for (int j = i + 1; j < limit; ++j) {
      consider({i, j});
      if (planar) continue;
      for (int k = j + 1; k < limit; ++k) consider({i, j, k});
    }
  }
  return best;
}

/// min over the box of the largest violation: the linear program in (x, delta) with
/// delta >= (q_j - x) . n_j and the box, by enumeration of its vertices (every d + 1 of its
/// constraints taken as equalities).
double BruteLeastViolation(const std::vector<HalfSpace>& hs, const Vec3& cap, bool planar) {
  const int d = planar ? 2 : 3;
  std::vector<Eigen::Vector4d> a;  // a . (x, y, z, delta) <= b, z unused when planar
  std::vector<double> b;
  for (const HalfSpace& h : hs) {
    a.push_back({-h.normal.x(), -h.normal.y(), -h.normal.z(), -1.0});
    b.push_back(-h.normal.dot(h.point));
  }
  for (int k = 0; k < d; ++k) {
    Eigen::Vector4d e = Eigen::Vector4d::Zero();
    e(k) = 1;
    a.push_back(e);
    b.push_back(cap[k]);
    a.push_back(-e);
    b.push_back(cap[k]);
  }
  const int m = static_cast<int>(a.size());
  std::vector<int> cols;
  for (int k = 0; k < d; ++k) cols.push_back(k);
  cols.push_back(3);
  double best = std::numeric_limits<double>::infinity();
  std::vector<int> pick(d + 1);
  auto solve = [&]() {
    Eigen::MatrixXd mat(d + 1, d + 1);
    Eigen::VectorXd rhs(d + 1);
    for (int r = 0; r <= d; ++r) {
      for (int c = 0; c <= d; ++c) mat(r, c) = a[pick[r]](cols[c]);
      rhs(r) = b[pick[r]];
    }
    if (std::abs(mat.determinant()) < 1e-12) return;
    const Eigen::VectorXd x = mat.partialPivLu().solve(rhs);
    Eigen::Vector4d full = Eigen::Vector4d::Zero();
    for (int c = 0; c <= d; ++c) full(cols[c]) = x(c);
    for (int i = 0; i < m; ++i) {
      if (a[i].dot(full) > b[i] + 1e-9) return;
    }
    best = std::min(best, full(3));
  };
  std::function<void(int, int)> choose = [&](int from, int depth) {
    if (depth == d + 1) {
      solve();
      return;
    }
    for (int i = from; i < m; ++i) {
      pick[depth] = i;
      choose(i + 1, depth + 1);
    }
  };
  choose(0, 0);
  return best;
}

TEST(NearestVelocity, WithoutThreatsIsThePreferredVelocityClampedIntoTheBox) {
  const Vec3 cap(5, 6, 3);
  EXPECT_EQ(NearestVelocity({}, {1, -2, 0.5}, cap, false).velocity, Vec3(1, -2, 0.5));
  EXPECT_EQ(NearestVelocity({}, {9, -8, 0.5}, cap, false).velocity, Vec3(5, -6, 0.5));
  EXPECT_EQ(NearestVelocity({}, {1, -2, 7}, cap, true).velocity, Vec3(1, -2, 0));
}

TEST(NearestVelocity, FeasibleIsTheNearestPointAndUsesTheBoxsCorner) {
  // One half-space x >= 4 (ahead at least 4 m/s) and y >= 5.5: the answer from (0, 0, 0) is
  // (4, 5.5, 0), outside eq 23's ellipsoid of semi-axes 5, 6, 3 but inside its box.
  const Vec3 cap(5, 6, 3);
  const std::vector<HalfSpace> h = {{{4, 0, 0}, Vec3::UnitX()}, {{0, 5.5, 0}, Vec3::UnitY()}};
  const VelocityChoice c = NearestVelocity(h, Vec3::Zero(), cap, false);
  EXPECT_TRUE(c.feasible);
  EXPECT_NEAR((c.velocity - Vec3(4, 5.5, 0)).norm(), 0.0, 1e-12);
  EXPECT_LE(c.violation_mps, 1e-12);
  // An oblique half-space whose nearest point lies beyond the box: the box's nearest feasible.
  const Vec3 n = Vec3(1, 1, 1).normalized();
  const VelocityChoice d = NearestVelocity({{4.5 * n, n}}, Vec3::Zero(), cap, false);
  EXPECT_TRUE(d.feasible);
  bool found;
  const Vec3 want = BruteNearest({{4.5 * n, n}}, Vec3::Zero(), cap, false, &found);
  ASSERT_TRUE(found);
  EXPECT_NEAR((d.velocity - want).norm(), 0.0, 1e-9);
}

TEST(NearestVelocity, MatchesBruteForceOnRandomProblems) {
  RandomStream rng(5, 0, 0);
  VelocityScratch scratch;
  int feasible = 0, infeasible = 0;
  for (int k = 0; k < 3000; ++k) {
    const bool planar = k % 3 == 0;
    const Vec3 cap(1 + 6 * rng.Uniform(), 1 + 6 * rng.Uniform(), 1 + 3 * rng.Uniform());
    const int count = 1 + static_cast<int>(5 * rng.Uniform());
    std::vector<HalfSpace> h;
    for (int i = 0; i < count; ++i) {
      Vec3 n = RandomVec(&rng, 1, planar);
      if (n.norm() < 0.1) n = Vec3::UnitX();
      h.push_back({RandomVec(&rng, 6, planar), n.normalized()});
    }
    const Vec3 preferred = RandomVec(&rng, 8, planar);
    const VelocityChoice c = NearestVelocity(h, preferred, cap, planar, &scratch);
    ASSERT_TRUE(InBox(c.velocity, cap, planar, 1e-9)) << k;
    bool found;
    const Vec3 want = BruteNearest(h, planar ? Vec3(preferred.x(), preferred.y(), 0) : preferred,
                                   cap, planar, &found);
    if (found) {
      ++feasible;
      ASSERT_TRUE(c.feasible) << k;
      EXPECT_NEAR((c.velocity - want).norm(), 0.0, 1e-7) << k;
      EXPECT_LE(c.violation_mps, 1e-9) << k;
    } else {
      ++infeasible;
      EXPECT_FALSE(c.feasible) << k;
      // The least violation: the linear program's value by enumeration of its vertices.
      const double want_violation = BruteLeastViolation(h, cap, planar);
      EXPECT_NEAR(c.violation_mps, MaxViolation(h, c.velocity), 1e-12);
      EXPECT_NEAR(c.violation_mps, want_violation, 1e-7) << k;
    }
  }
  EXPECT_GT(feasible, 500);  // both cases were exercised
  EXPECT_GT(infeasible, 100);
}

TEST(NearestVelocity, InfeasibleTakesTheLeastViolation) {
  // x >= 3 and x <= -3 cannot both hold: x = 0 violates each by 3; y and z stay free (nearest
  // is not asked for then: any y, z in the box is as good).
  const std::vector<HalfSpace> h = {{{3, 0, 0}, Vec3::UnitX()}, {{-3, 0, 0}, -Vec3::UnitX()}};
  const VelocityChoice c = NearestVelocity(h, {2, 1, 0}, {5, 6, 3}, false);
  EXPECT_FALSE(c.feasible);
  EXPECT_NEAR(c.velocity.x(), 0.0, 1e-12);
  EXPECT_NEAR(c.violation_mps, 3.0, 1e-12);
  // A half-space beyond the box (x >= 8 with a 5 m/s cap): the box's face, violated by 3.
  const VelocityChoice d =
      NearestVelocity({{{8, 0, 0}, Vec3::UnitX()}}, Vec3::Zero(), {5, 6, 3}, true);
  EXPECT_FALSE(d.feasible);
  EXPECT_NEAR(d.velocity.x(), 5.0, 1e-12);
  EXPECT_NEAR(d.violation_mps, 3.0, 1e-12);
  EXPECT_EQ(d.velocity.z(), 0.0);
}

// ---- the variant on one command ------------------------------------------------------------

TEST(AvoidPredicted, ActsOnlyOnAConflictAndThenClearsIt) {
  PredictiveAvoidanceSpec p;
  p.horizon_s = 8;
  const VelocityCommandGains v;
  const FollowerState self{{0, 0, -3000}, {80, 0, 0}, 0.0};
  const Vec3 leader_vel(80, 0, 0);
  ApfCommand apf;
  apf.forward_mps = 1.0;
  apf.lateral_mps = -0.5;
  apf.up_mps = 0.25;
  VelocityScratch scratch;
  // An intruder 60 m behind, overtaking at 10 m/s on the follower's track, radius 30.
  std::vector<Threat> threats = {{{-60, 0, -3000}, {90, 0, 0}, 30, 5, 1.0}};
  ApfCommand cmd = apf;
  // Off: nothing.
  PredictiveAvoidanceSpec off = p;
  off.horizon_s = 0;
  AvoidanceOutcome o =
      AvoidPredicted(off, v, false, 1.0, 1e9, self, leader_vel, threats, &cmd, &scratch);
  EXPECT_FALSE(o.acted);
  EXPECT_EQ(cmd.forward_mps, apf.forward_mps);
  // Beyond the sensing range: not sensed.
  o = AvoidPredicted(p, v, false, 1.0, 20, self, leader_vel, threats, &cmd, &scratch);
  EXPECT_EQ(o.sensed, 0);
  EXPECT_FALSE(o.acted);
  // Sensed and in conflict: the command leaves the obstacle's velocity obstacle.
  o = AvoidPredicted(p, v, false, 1.0, 1e9, self, leader_vel, threats, &cmd, &scratch);
  EXPECT_EQ(o.sensed, 1);
  EXPECT_EQ(o.conflicts, 1);
  EXPECT_TRUE(o.acted);
  const Vec3 c(cmd.forward_mps, cmd.lateral_mps, -cmd.up_mps);
  EXPECT_TRUE(InBox(c, v.cap_mps, false, 1e-12));
  if (o.feasible) {
    const Vec3 new_vel = leader_vel + c;  // heading 0: the follower frame is NED's
    EXPECT_FALSE(InConflict(threats[0].pos_ned_m - self.pos_ned_m, threats[0].vel_ned_mps - new_vel,
                            35 - 1e-6, p.horizon_s));
  }
  // Passing 200 m abeam: no conflict, the command's bits untouched.
  threats[0].pos_ned_m = {-60, 200, -3000};
  cmd = apf;
  o = AvoidPredicted(p, v, false, 1.0, 1e9, self, leader_vel, threats, &cmd, &scratch);
  EXPECT_EQ(o.sensed, 1);
  EXPECT_FALSE(o.acted);
  EXPECT_EQ(cmd.forward_mps, apf.forward_mps);
  EXPECT_EQ(cmd.lateral_mps, apf.lateral_mps);
  EXPECT_EQ(cmd.up_mps, apf.up_mps);
}

// ---- the follower's track turning with the formation (`turn`) ------------------------------

// Where a body at the origin with velocity w (forward, right, down) is after tau when its
// velocity turns at omega about down (a coordinated turn), and where it is then relative to a
// threat flying straight, by brute force: the arc integrated in steps of 1 ms.
double LeastDistanceOnTheArc(const Vec3& r, const Vec3& threat_vel, const Vec3& w, double omega,
                             double horizon, double* when) {
  double least = r.norm();
  *when = 0;
  Vec3 pos = Vec3::Zero();
  const double dt = 1e-3;
  for (int k = 1; k * dt <= horizon + 1e-12; ++k) {
    const double tau = (k - 0.5) * dt;  // the midpoint's velocity over the step
    const double a = omega * tau;
    pos += dt * Vec3(std::cos(a) * w.x() - std::sin(a) * w.y(),
                     std::sin(a) * w.x() + std::cos(a) * w.y(), w.z());
    const double d = (r + (k * dt) * threat_vel - pos).norm();
    if (d < least) {
      least = d;
      *when = k * dt;
    }
  }
  return least;
}

TEST(TurnedTrack, IsTheClosestApproachOnTheArc) {
  // A formation at 85 m/s climbing at 2 m/s, turning right at 4 deg/s; threats from behind
  // and from the side, flying straight.
  const Vec3 w(85, 1.5, -2);
  const double omega = 4 * kDegToRad;
  const Vec3 threat_vel(92, -3, 0);
  for (const Vec3& r : {Vec3(-43, 74, 0), Vec3(-120, 30, 5), Vec3(50, 150, -10)}) {
    double when = 0;
    const double least = LeastDistanceOnTheArc(r, threat_vel, w, omega, 8, &when);
    const TurnedEncounter e = TurnedTrack(r, threat_vel, false, w, omega, 40, 8);
    // The polyline's sag: omega |w| (8 / 16)^2 / 8 = 0.19 m.
    EXPECT_NEAR(e.miss_m, least, 0.2) << r.transpose();
    EXPECT_NEAR(e.t_s, when, 0.1) << r.transpose();
    EXPECT_EQ(e.conflict, least < 40) << r.transpose();
    // The straight problem at tau_c gives the arc's distance there (the polyline's, within
    // its sag).
    const Vec3 x(e.scale * w.x(), e.scale * w.y(), w.z());
    EXPECT_NEAR((e.r_m + e.t_s * (e.threat_vel_mps - x)).norm(), e.miss_m, 0.2);
  }
  // A threat that turns with the formation and keeps its place: never closer.
  const TurnedEncounter together = TurnedTrack(Vec3(0, 50, 0), w, true, w, omega, 40, 8);
  EXPECT_FALSE(together.conflict);
  EXPECT_NEAR(together.miss_m, 50, 1e-9);
  // Flying straight (a vanishing rate): the straight closest point of approach.
  const Vec3 r(-60, 20, 0), v(10, 0, 0);
  const TurnedEncounter straight =
      TurnedTrack(r, Vec3(95, 0, 0), false, Vec3(85, 0, 0), 1e-12, 40, 8);
  EXPECT_NEAR(straight.t_s, Cpa(r, v).t_s, 1e-6);
  EXPECT_NEAR(straight.miss_m, Cpa(r, v).miss_m, 1e-6);
  EXPECT_EQ(straight.conflict, InConflict(r, v, 40, 8));
}

TEST(AvoidPredicted, TurnPredictsTheFormationsTurnThatTheStraightLineMisses) {
  // The follower in formation, 85 m/s north, the formation turning right at 4 deg/s; an
  // intruder (radius 30 m, 10 m buffer) flying straight north at 92 m/s, 74 m to the right: on a
  // straight prediction it passes 74 m abeam; on the arc the follower turns into it 5 s on.
  PredictiveAvoidanceSpec p;
  p.horizon_s = 8;
  p.cap_scale = 3;
  const VelocityCommandGains v;
  const double omega = 4 * kDegToRad;
  const Vec3 leader_vel(85, 0, 0);
  FollowerState self{{0, 0, -3000}, leader_vel, 0.0, omega};
  double when = 0;
  const Vec3 r(-43.7, 73.8, 0);
  ASSERT_LT(LeastDistanceOnTheArc(r, Vec3(92, 0, 0), leader_vel, omega, 8, &when), 2.0);
  const std::vector<Threat> threats = {{Vec3(-43.7, 73.8, -3000), {92, 0, 0}, 30, 10, 1.0, false}};
  const ApfCommand apf;  // in its slot: no formation command
  VelocityScratch scratch;
  // Straight: no conflict, the command (and the follower) flies into it.
  ApfCommand straight = apf;
  const AvoidanceOutcome off =
      AvoidPredicted(p, v, false, 1.0, 160, self, leader_vel, threats, &straight, &scratch);
  EXPECT_FALSE(off.acted);
  // Turned: a conflict, and the command it chooses keeps the arc out of the sphere.
  p.turn = true;
  ApfCommand turned = apf;
  const AvoidanceOutcome on =
      AvoidPredicted(p, v, false, 1.0, 160, self, leader_vel, threats, &turned, &scratch);
  ASSERT_TRUE(on.acted);
  EXPECT_TRUE(on.feasible);
  const Vec3 c(turned.forward_mps, turned.lateral_mps, -turned.up_mps);
  EXPECT_TRUE(InBox(c, v.cap_mps * p.cap_scale, false, 1e-12));
  const double clear = LeastDistanceOnTheArc(r, Vec3(92, 0, 0), leader_vel + c, omega, 8, &when);
  EXPECT_GT(clear, 40) << c.transpose();
  // The option needs a turn: at a zero rate it is the straight prediction, to the bit.
  self.turn_rate_rps = 0;
  ApfCommand level = apf;
  EXPECT_FALSE(
      AvoidPredicted(p, v, false, 1.0, 160, self, leader_vel, threats, &level, &scratch).acted);
}

}  // namespace
}  // namespace wingman
