// The documented variants of the APF law (docs/MODEL.md, "Law variants") in flight: latency
// compensation, slot assignment at a shape change, a time-to-contact radius for moving
// obstacles, the avoidance cap scale and predictive avoidance. Each does what it says, and each
// is off by default. Their pure functions are tested beside the rest
// (tests/unit/formation_test.cpp for AssignSlots, tests/unit/apf_test.cpp for
// ClosingSpeedRadius and the cap scale, tests/unit/avoidance_test.cpp for the closest point of
// approach, ORCA's half-spaces and the velocity-space solver).

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <sstream>
#include <string>

#include "campaign_runs.h"
#include "wingman/config.h"
#include "wingman/mc/runner.h"
#include "wingman/sim.h"
#include "wingman/simd.h"

namespace wingman {
namespace {

std::string Paper(const std::string& name) {
  return std::string(WINGMAN_SOURCE_DIR) + "/configs/paper/" + name;
}

// ---- slot assignment ----------------------------------------------------------------------

/// The 2D paper scenario cut to a wall that is ordered into its mirror image at t = 5 s: the
/// same four slots listed the other way round.
ScenarioSpec MirroredWall(bool assign) {
  const std::string text = std::string(R"(duration_s: 60
followers: 4
spacing_m: 50
initial_shape: wall
leader: {north_m: 0, east_m: 0, altitude_m: 3048, heading_deg: 0}
formation_law: apf
apf: {dimensions: 2, grid: {half_extent_m: 300, spacing_m: 2}, slot_assignment: )") +
                           (assign ? "1" : "0") + R"(}
schedule:
  - {time_s: 5, shape: {name: custom, label: mirrored,
     slots: [[0, -50, 0], [0, -100, 0], [0, 50, 0], [0, 100, 0]]}}
)";
  return ParseScenario(text, "mirrored.yaml");
}

TEST(SlotAssignment, AMirroredWallIsHeldInsteadOfCrossed) {
  const ScenarioSpec paper = MirroredWall(false), assigned = MirroredWall(true);
  EXPECT_FALSE(paper.apf.slot_assignment);
  EXPECT_TRUE(assigned.apf.slot_assignment);
  const RunResult a = Simulate(paper, Prepare(paper)), b = Simulate(assigned, Prepare(assigned));
  ASSERT_EQ(a.status, RunStatus::kOk) << a.message;
  ASSERT_EQ(b.status, RunStatus::kOk) << b.message;
  ASSERT_EQ(b.metrics.formations.size(), 2u);
  // Recorded: F1 takes the listed slot 2 (0, 50), F2 slot 3, F3 slot 0, F4 slot 1.
  EXPECT_TRUE(a.metrics.formations[1].assignment.empty());
  EXPECT_EQ(b.metrics.formations[1].assignment, (std::vector<int>{2, 3, 0, 1}));
  EXPECT_TRUE(b.metrics.formations[0].assignment.empty());  // the initial shape is not assigned
  // Assigned, the followers are already in their slots: the formation holds within the hold
  // time; the paper's law crosses the wall over the leader (or never gets there).
  ASSERT_TRUE(b.metrics.formations[1].reached_after_s);
  EXPECT_LE(*b.metrics.formations[1].reached_after_s, 0.5);
  EXPECT_TRUE(!a.metrics.formations[1].reached_after_s ||
              *a.metrics.formations[1].reached_after_s > 10.0);
  // The slot errors use the assigned slots: small all run long.
  EXPECT_LT(b.metrics.rms_formation_error_m, 2.0);
  EXPECT_GT(a.metrics.rms_formation_error_m, 20.0);
  EXPECT_GT(b.metrics.min_separation.min_m, 45.0);
  EXPECT_LT(a.metrics.min_separation.min_m, b.metrics.min_separation.min_m);
}

// ---- latency compensation -----------------------------------------------------------------

TEST(LatencyCompensation, DeadReckoningRemovesTheLagOfAConstantVelocityNeighbour) {
  // The leader, F1 and F2 fly at their own constant velocities; the link delivers their
  // states 1 s late. F1's field built from the packets is off by v x 1 s; dead-reckoned by
  // the age it is the field of the true instant.
  const ScenarioSpec s = LoadScenarioFile(Paper("apf-2d-nofly.yaml"));
  auto state = [](double t, const Vec3& p0, const Vec3& v) {
    Kinematics k;
    k.pos_ned_m = p0 + t * v;
    k.vel_ned_mps = v;
    k.speed_mps = v.norm();
    k.psi_rad = std::atan2(v.y(), v.x());
    return k;
  };
  const Vec3 vl(82, 0, 0), v1(82, 0, 0), v2(85, 3, 0), v3(82, 0, 0), v4(80, -2, 0);
  const Vec3 p[5] = {
      {0, 0, -3048}, {0, 50, -3048}, {0, 90, -3048}, {0, -50, -3048}, {0, -100, -3048}};
  const Vec3 v[5] = {vl, v1, v2, v3, v4};
  const double t = 30.0, age = 1.0;
  std::vector<Kinematics> now, packets, reckoned;
  for (int i = 0; i < 5; ++i) {
    now.push_back(state(t, p[i], v[i]));
    packets.push_back(state(t - age, p[i], v[i]));
    reckoned.push_back(DeadReckoned(packets.back(), age));
  }
  const Field truth = BuildFollowerField(s, now, 1, t, s.initial_shape);
  const Field lagged = BuildFollowerField(s, packets, 1, t, s.initial_shape);
  const Field fixed = BuildFollowerField(s, reckoned, 1, t, s.initial_shape);
  ASSERT_EQ(truth.repulsors.size(), fixed.repulsors.size());
  EXPECT_NEAR((lagged.origin_ned_m - truth.origin_ned_m).norm(), 82.0, 1e-9);
  EXPECT_LT((fixed.origin_ned_m - truth.origin_ned_m).norm(), 1e-9);
  EXPECT_LT((fixed.goal_ned_m - truth.goal_ned_m).norm(), 1e-9);
  for (std::size_t r = 0; r < truth.repulsors.size(); ++r) {
    if (truth.repulsors[r].kind == RepulsorKind::kNoFlyZone) continue;  // at F1's own height
    EXPECT_LT((fixed.repulsors[r].centre_ned_m - truth.repulsors[r].centre_ned_m).norm(), 1e-9);
    EXPECT_GT((lagged.repulsors[r].centre_ned_m - truth.repulsors[r].centre_ned_m).norm(), 79.0);
  }
  // Relative to F1, F2 drifts at v2 - v1 = (3, 3) m/s: the lagged field has it 4.2 m off
  // where it is relative to F1's (equally old) report; the compensated one exactly there.
  const Vec3 truth_rel = now[2].pos_ned_m - now[1].pos_ned_m;
  const Vec3 lagged_rel = lagged.repulsors[1].centre_ned_m - packets[1].pos_ned_m;
  const Vec3 fixed_rel = fixed.repulsors[1].centre_ned_m - reckoned[1].pos_ned_m;
  EXPECT_NEAR((lagged_rel - truth_rel).norm(), (v2 - v1).norm() * age, 1e-9);
  EXPECT_LT((fixed_rel - truth_rel).norm(), 1e-9);
}

TEST(LatencyCompensation, AlongATurnTheArcAndTheHeadingAreDeadReckoned) {
  // An aircraft in a coordinated turn at 15 deg of bank and 82 m/s (no wind): circle of
  // radius R = V^2 / (g tan phi) about a fixed centre, heading rate V / R.
  const double v = 82.0, phi = Deg(15), r = v * v / (kG0 * std::tan(phi)), w = v / r;
  auto on_circle = [&](double t) {
    Kinematics k;
    const double psi = w * t;  // heading north at t = 0, turning right (east)
    k.pos_ned_m = {r * std::sin(psi), r * (1 - std::cos(psi)), -3048};
    k.vel_ned_mps = {v * std::cos(psi), v * std::sin(psi), 0};
    k.speed_mps = v;
    k.psi_rad = psi;
    k.phi_rad = phi;
    return k;
  };
  const Kinematics packet = on_circle(10.0), truth = on_circle(11.0);
  const Kinematics arc = DeadReckoned(packet, 1.0, true);
  const Kinematics line = DeadReckoned(packet, 1.0);
  EXPECT_LT((arc.pos_ned_m - truth.pos_ned_m).norm(), 1e-9);
  EXPECT_LT((arc.vel_ned_mps - truth.vel_ned_mps).norm(), 1e-9);
  EXPECT_NEAR(arc.psi_rad, truth.psi_rad, 1e-12);
  // Straight, the position is off by about V^2 t^2 / (2 R) and the heading by w t.
  EXPECT_NEAR((line.pos_ned_m - truth.pos_ned_m).norm(), v * v / (2 * r), 0.01);
  EXPECT_EQ(line.psi_rad, packet.psi_rad);
  // Wings level: the two agree.
  Kinematics level = packet;
  level.phi_rad = 0;
  EXPECT_EQ(DeadReckoned(level, 1.0, true).pos_ned_m, DeadReckoned(level, 1.0).pos_ned_m);
}

TEST(LatencyCompensation, ChangesTheFlightOnlyWhenTheLinkIsLate) {
  ScenarioSpec s = LoadScenarioFile(Paper("apf-2d-nofly.yaml"));
  s.duration_s = 60;  // the vic and the turn to the west
  ScenarioSpec late = s;
  late.disturbances.latency_s = 1.0;
  ScenarioSpec late_fixed = late, fixed = s;
  late_fixed.apf.latency_compensation = 1.0;
  fixed.apf.latency_compensation = 1.0;
  const RunResult a = Simulate(s, Prepare(s)), b = Simulate(fixed, Prepare(fixed));
  const RunResult c = Simulate(late, Prepare(late)), d = Simulate(late_fixed, Prepare(late_fixed));
  // No latency: nothing to compensate, the same bits.
  EXPECT_EQ(a.metrics.rms_formation_error_m, b.metrics.rms_formation_error_m);
  EXPECT_EQ(a.metrics.min_separation.min_m, b.metrics.min_separation.min_m);
  // With a 1 s latency the compensated flight differs, and its slot error during the turn is
  // smaller.
  EXPECT_NE(c.metrics.rms_formation_error_m, d.metrics.rms_formation_error_m);
  EXPECT_LT(d.metrics.rms_formation_error_m, c.metrics.rms_formation_error_m);
}

// ---- moving obstacles: time-to-contact radius and avoidance cap scale -----------------------

TEST(ClosingSpeedRadius, SetsTheObstaclesRadiusInTheField) {
  ScenarioSpec s = LoadScenarioFile(Paper("apf-3d-moving-obstacle.yaml"));
  ASSERT_FALSE(s.world.obstacles.empty());
  const Obstacle& o = s.world.obstacles[0];
  std::vector<Kinematics> a(s.followers + 1);
  for (int i = 0; i <= s.followers; ++i) {
    a[i].pos_ned_m = i == 0 ? s.leader.pos_ned_m : s.follower_init[i - 1].pos_ned_m;
    a[i].vel_ned_mps = {82.3111, 0, 0};
    a[i].speed_mps = 82.3111;
  }
  const int f = 1;
  auto obstacle_r0 = [&](const ScenarioSpec& spec) {
    const Field field = BuildFollowerField(spec, a, f, 0.0, spec.initial_shape);
    for (const Repulsor& r : field.repulsors) {
      if (r.kind == RepulsorKind::kObstacle) return r.r0_m;
    }
    return -1.0;
  };
  EXPECT_DOUBLE_EQ(obstacle_r0(s), o.repulsive_radius_m);
  s.apf.time_to_contact_s = 10;
  const Vec3 dp = CentreAt(o, 0.0) - a[f].pos_ned_m, dv = o.velocity_ned_mps - a[f].vel_ned_mps;
  const double closing = -dp.dot(dv) / dp.norm();
  ASSERT_GT(closing, 5.0);  // the paper's intruder closes from behind at about 10 m/s
  EXPECT_NEAR(obstacle_r0(s), o.radius_m + closing * 10.0, 1e-9);
  EXPECT_GT(obstacle_r0(s), o.repulsive_radius_m);
}

// ---- predictive avoidance ------------------------------------------------------------------

/// Straight and level in a wall, and an intruder of radius 40 m overtaking from 300 m behind
/// at 14 m/s on F1's track: a centred pass the paper's law cannot sidestep inside the
/// obstacle's 60 m repulsive radius at eq 23's caps (../shared/design/ANCHORS-avoidance-and-
/// rare-events.md, its last row).
ScenarioSpec CollisionCourse(double horizon_s) {
  return ParseScenario(R"(duration_s: 60
followers: 4
spacing_m: 50
initial_shape: wall
leader: {north_m: 0, east_m: 0, altitude_m: 3048, heading_deg: 0}
formation_law: apf
apf:
  dimensions: 3
  grid: {half_extent_m: 160, half_height_m: 100, spacing_m: 4}
  predictive_avoidance: {horizon_s: )" +
                           std::to_string(horizon_s) +
                           R"(}
world:
  obstacles:
    - {north_m: -300, east_m: 50, altitude_m: 3048, radius_m: 40, repulsive_radius_m: 60,
       velocity_ned_mps: [96.3111, 0, 0]}
)",
                       "collision-course.yaml");
}

TEST(PredictiveAvoidance, AvoidsTheConstantVelocityIntruderThePapersLawHits) {
  const ScenarioSpec paper = CollisionCourse(0), predictive = CollisionCourse(8);
  EXPECT_FALSE(paper.apf.predictive.On());
  EXPECT_TRUE(predictive.apf.predictive.On());
  const RunResult a = Simulate(paper, Prepare(paper));
  const RunResult b = Simulate(predictive, Prepare(predictive));
  ASSERT_EQ(a.status, RunStatus::kOk) << a.message;
  ASSERT_EQ(b.status, RunStatus::kOk) << b.message;
  // The paper's law: F1 is overrun (tens of metres inside the sphere).
  EXPECT_GE(a.metrics.obstacle_collisions, 1);
  EXPECT_LT(a.metrics.obstacle_clearance.at(0).min_m, -20.0);
  // ... though it sensed the intruder (within the grid's 160 m) early enough for a velocity in
  // its caps to keep it out: the law failed, not the sensing.
  const Event* contact = nullptr;
  for (const Event& e : a.metrics.events) {
    if (e.kind == EventKind::kObstacleContact && e.a == 1 && !contact) contact = &e;
  }
  ASSERT_NE(contact, nullptr);
  EXPECT_TRUE(contact->at_start.avoidable);
  EXPECT_FALSE(contact->at_start.sensed_too_late);
  EXPECT_LT(contact->at_start.sensed_s, contact->start_s - 5.0);
  // Predicted 8 s ahead, the follower leaves the intruder's track in time, with margin, and
  // nobody collides on the way.
  EXPECT_EQ(b.metrics.obstacle_collisions, 0);
  EXPECT_GT(b.metrics.obstacle_clearance.at(0).min_m, 5.0);
  EXPECT_EQ(b.metrics.collisions, 0);
  EXPECT_GT(b.metrics.min_separation.min_m, 20.0);
}

TEST(PredictiveAvoidance, SensesNothingBeyondTheSensingRange) {
  // Sensed only from 45 m off its surface (about 3 s before contact), the intruder cannot be
  // escaped at the caps: the variant needs to know of it in time.
  ScenarioSpec late = CollisionCourse(8);
  late.world.sensing_range_m = 45;
  const RunResult r = Simulate(late, Prepare(late));
  ASSERT_EQ(r.status, RunStatus::kOk) << r.message;
  EXPECT_GE(r.metrics.obstacle_collisions, 1);
  // Sensed about 4 s before the contact, a constant velocity at the caps' corner (5 m/s
  // forward, 6 m/s aside) would still have passed it: the contact is the law's (the airframe's
  // lag keeps the follower from reaching that velocity in time), not the sensing's.
  int contacts = 0;
  for (const Event& e : r.metrics.events) {
    if (e.kind != EventKind::kObstacleContact || e.a == 0) continue;
    ++contacts;
    EXPECT_TRUE(e.at_start.avoidable) << AircraftLabel(e.a);
    EXPECT_GT(e.at_start.sensed_s, e.start_s - 5.0) << AircraftLabel(e.a);
  }
  EXPECT_GE(contacts, 1);
}

TEST(PredictiveAvoidance, AContactSensedTooLateToEscapeAtTheCapsSaysSo) {
  // Sensed 15 m off its surface (about 1 s before contact): no velocity in the caps escapes.
  ScenarioSpec late = CollisionCourse(8);
  late.world.sensing_range_m = 15;
  const RunResult r = Simulate(late, Prepare(late));
  ASSERT_EQ(r.status, RunStatus::kOk) << r.message;
  int contacts = 0;
  for (const Event& e : r.metrics.events) {
    if (e.kind != EventKind::kObstacleContact || e.a == 0) continue;
    ++contacts;
    EXPECT_TRUE(e.at_start.sensed_too_late) << AircraftLabel(e.a);
    EXPECT_FALSE(e.at_start.avoidable) << AircraftLabel(e.a);
  }
  EXPECT_GE(contacts, 1);
}

/// The shipped 3D campaign cut to `runs` runs, with the variant on (the followers heeding one
/// another too), written where the test's files go.
std::string PredictiveCampaign(int runs) {
  std::string text = mc::Slurp(std::string(WINGMAN_SOURCE_DIR) +
                               "/configs/campaigns/apf-3d-moving-obstacle-10k.yaml");
  auto replace = [&](const std::string& from, const std::string& to) {
    const std::size_t at = text.find(from);
    ASSERT_NE(at, std::string::npos) << from;
    text.replace(at, from.size(), to);
  };
  replace("runs: 10000", "runs: " + std::to_string(runs));
  replace("scenario: ../paper/",
          "scenario: " + std::string(WINGMAN_SOURCE_DIR) + "/configs/paper/");
  replace("overrides: {apf.velocity.avoidance_cap_aircraft: 0}",
          "overrides: {apf.velocity.avoidance_cap_aircraft: 0, "
          "apf.predictive_avoidance.horizon_s: 8, apf.predictive_avoidance.buffer_m: 20, "
          "apf.predictive_avoidance.aircraft: 1, apf.predictive_avoidance.cap_scale: 2}");
  const std::string path = mc::TestPath("predictive.yaml");
  std::ofstream(path) << text;
  return path;
}

TEST(PredictiveAvoidance, EveryPathAndThreadCountFliesTheSameBits) {
  const mc::CampaignSpec c = mc::LoadCampaign(PredictiveCampaign(16));
  ASSERT_TRUE(c.overrides.size() >= 4);
  auto options = [](const std::string& out, int threads) {
    mc::RunnerOptions o;
    o.out_path = out;
    o.threads = threads;
    o.progress = false;
    return o;
  };
  const SimdPath active = ActiveSimdPath();
  SetSimdPath(SimdPath::kScalar);
  const std::string scalar = mc::Temp("scalar.db");
  ASSERT_EQ(mc::RunCampaign(c, options(scalar, 1)).executed, c.runs);
  const std::vector<mc::RunRecord> want = mc::Rows(scalar);
  for (SimdPath p : SupportedSimdPaths()) {
    SCOPED_TRACE(SimdPathName(p));
    SetSimdPath(p);
    const std::string db = mc::Temp(std::string("path-") + SimdPathName(p) + ".db");
    ASSERT_EQ(mc::RunCampaign(c, options(db, 2)).executed, c.runs);
    mc::ExpectSameRows(want, mc::Rows(db));
    // Side by side (one SimulateBatch) and alone: the same records.
    const mc::RunContext ctx = mc::MakeRunContext(c);
    std::vector<long> ids(c.runs);
    for (long i = 0; i < c.runs; ++i) ids[i] = i;
    std::vector<mc::RunRecord> alone;
    for (long id : ids) alone.push_back(mc::ExecuteRun(c, ctx, id));
    mc::ExpectSameRows(alone, mc::ExecuteRuns(c, ctx, ids));
    mc::ExpectSameRows(want, alone);
  }
  SetSimdPath(active);
}

// A missed shape says how long its follower spent avoiding in the shape's window: the 3D
// campaign's intruder overtakes through the arrow, and the followers it holds off miss it.
TEST(PredictiveAvoidance, AMissedShapeSaysHowLongItsFollowerAvoided) {
  const mc::CampaignSpec c = mc::LoadCampaign(PredictiveCampaign(60));
  const mc::RunContext ctx = mc::MakeRunContext(c);
  int unreached = 0, avoiding = 0;
  for (long id = 0; id < c.runs; ++id) {
    const mc::RunRecord r = mc::ExecuteRun(c, ctx, id);
    for (const mc::EventRow& e : r.events) {
      if (e.kind != "formation_unreached") {
        EXPECT_TRUE(std::isnan(e.avoiding_s)) << e.kind;
        EXPECT_FALSE(e.avoiding) << e.kind;
        continue;
      }
      ++unreached;
      EXPECT_GE(e.avoiding_s, 0.0);
      EXPECT_LE(e.avoiding_s, e.duration_s + 1e-9);
      EXPECT_EQ(e.avoiding, e.avoiding_s > 0.0);
      avoiding += e.avoiding;
    }
  }
  // 18 missed shapes in these 60 runs (2026-12-22), 8 of them with their follower avoiding.
  EXPECT_GT(unreached, 0);
  EXPECT_GT(avoiding, 0);
}

// ---- off by default ------------------------------------------------------------------------

void ExpectSameBits(const RunResult& a, const RunResult& b) {
  EXPECT_EQ(a.status, b.status);
  EXPECT_EQ(a.steps, b.steps);
  EXPECT_EQ(a.metrics.rms_formation_error_m, b.metrics.rms_formation_error_m);
  EXPECT_EQ(a.metrics.min_separation.min_m, b.metrics.min_separation.min_m);
  ASSERT_EQ(a.metrics.pairs.size(), b.metrics.pairs.size());
  for (std::size_t i = 0; i < a.metrics.pairs.size(); ++i) {
    EXPECT_EQ(a.metrics.pairs[i].min_m, b.metrics.pairs[i].min_m);
  }
  ASSERT_EQ(a.metrics.clearances.size(), b.metrics.clearances.size());
  for (std::size_t i = 0; i < a.metrics.clearances.size(); ++i) {
    EXPECT_EQ(a.metrics.clearances[i].min_m, b.metrics.clearances[i].min_m);
  }
  ASSERT_EQ(a.metrics.formations.size(), b.metrics.formations.size());
  for (std::size_t i = 0; i < a.metrics.formations.size(); ++i) {
    EXPECT_EQ(a.metrics.formations[i].reached_after_s, b.metrics.formations[i].reached_after_s);
    EXPECT_TRUE(b.metrics.formations[i].assignment.empty());
  }
}

std::string ReadText(const std::string& path) {
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

TEST(LawVariants, AreOffByDefaultAndTheirOffValuesFlyThePapersBits) {
  // The 3D paper scenario as shipped, and its text with every variant's key written out at
  // its off value; both with a 1 s link latency (so that compensation would have work).
  const std::string text = ReadText(Paper("apf-3d-moving-obstacle.yaml"));
  const std::string block = "apf:\n  dimensions: 3\n";
  ASSERT_NE(text.find(block), std::string::npos);
  std::string off_text = text;
  off_text.replace(off_text.find(block), block.size(),
                   block +
                       "  latency_compensation: 0\n  latency_compensation_turn: 0\n"
                       "  slot_assignment: false\n"
                       "  time_to_contact_s: 0\n"
                       "  predictive_avoidance: {horizon_s: 0, buffer_m: 10, aircraft: 0, "
                       "aircraft_buffer_m: 10, cap_scale: 1, turn: 0}\n");
  const std::string caps = "caps_mps: [5, 6, 3]}";  // the eq 23 line the scenario writes out
  ASSERT_NE(off_text.find(caps), std::string::npos);
  off_text.replace(off_text.find(caps), caps.size(),
                   "caps_mps: [5, 6, 3], avoidance_cap_scale: 1, avoidance_cap_aircraft: 1}");
  ScenarioSpec shipped = ParseScenario(text, "shipped.yaml");
  ScenarioSpec off = ParseScenario(off_text, "off.yaml");
  EXPECT_EQ(shipped.apf.latency_compensation, 0.0);
  EXPECT_FALSE(shipped.apf.slot_assignment);
  EXPECT_EQ(shipped.apf.time_to_contact_s, 0.0);
  EXPECT_EQ(shipped.apf.velocity.avoidance_cap_scale, 1.0);
  EXPECT_FALSE(shipped.apf.predictive.On());
  for (ScenarioSpec* x : {&shipped, &off}) {
    x->duration_s = 60;  // the intruder's pass, the turn and the arrow (t = 25 s)
    x->disturbances.latency_s = 1.0;
  }
  const RunResult base = Simulate(shipped, Prepare(shipped));
  ExpectSameBits(base, Simulate(off, Prepare(off)));
  // Each variant on changes the flight: the keys are wired.
  auto differs = [&](const ScenarioSpec& on) {
    const RunResult r = Simulate(on, Prepare(on));
    return r.metrics.rms_formation_error_m != base.metrics.rms_formation_error_m;
  };
  ScenarioSpec on = shipped;
  on.apf.latency_compensation = 1;
  EXPECT_TRUE(differs(on)) << "latency_compensation";
  on = shipped;
  on.apf.time_to_contact_s = 10;
  EXPECT_TRUE(differs(on)) << "time_to_contact_s";
  on = shipped;
  on.apf.velocity.avoidance_cap_scale = 3;
  EXPECT_TRUE(differs(on)) << "avoidance_cap_scale";
  on = shipped;
  on.apf.predictive.horizon_s = 8;
  EXPECT_TRUE(differs(on)) << "predictive_avoidance";
  on.apf.predictive.aircraft = true;  // the neighbours in the turn (from t = 20 s) ...
  on.apf.predictive.buffer_m = 30;
  ScenarioSpec turned = on;  // ... on the formation's turned track
  turned.apf.predictive.turn = true;
  EXPECT_NE(Simulate(turned, Prepare(turned)).metrics.rms_formation_error_m,
            Simulate(on, Prepare(on)).metrics.rms_formation_error_m)
      << "predictive_avoidance.turn";
  on = shipped;
  on.apf.slot_assignment = true;
  ASSERT_TRUE(on.schedule[1].shape);  // the arrow, listed the other way round
  std::reverse(on.schedule[1].shape->slots.begin(), on.schedule[1].shape->slots.end());
  EXPECT_TRUE(differs(on)) << "slot_assignment";
}

TEST(LawVariants, BadValuesAreRefusedWithTheirKey) {
  auto error = [](const std::string& apf) {
    try {
      (void)ParseScenario("duration_s: 10\nformation_law: apf\napf: " + apf + "\n", "bad.yaml");
    } catch (const ConfigError& e) {
      return std::string(e.what());
    }
    return std::string("accepted");
  };
  EXPECT_NE(error("{slot_assignment: 0.5}").find("apf.slot_assignment"), std::string::npos);
  EXPECT_NE(error("{slot_assignment: 0.5}").find("expected true, false, 0 or 1"),
            std::string::npos);
  EXPECT_NE(error("{slot_assignment: yes}").find("apf.slot_assignment"), std::string::npos);
  EXPECT_NE(error("{latency_compensation: 1.5}").find("apf.latency_compensation"),
            std::string::npos);
  EXPECT_NE(error("{time_to_contact_s: -1}").find("apf.time_to_contact_s"), std::string::npos);
  EXPECT_NE(
      error("{velocity: {avoidance_cap_scale: 0.5}}").find("apf.velocity.avoidance_cap_scale"),
      std::string::npos);
  EXPECT_EQ(error("{slot_assignment: 1, latency_compensation: 0.5}"), "accepted");
  EXPECT_EQ(error("{slot_assignment: true}"), "accepted");
  EXPECT_EQ(error("{latency_compensation: 1, latency_compensation_turn: 1}"), "accepted");
  EXPECT_EQ(error("{velocity: {avoidance_cap_scale: 2, avoidance_cap_aircraft: 0}}"), "accepted");
  EXPECT_NE(error("{velocity: {avoidance_cap_aircraft: 0.3}}")
                .find("apf.velocity.avoidance_cap_aircraft"),
            std::string::npos);
  EXPECT_NE(error("{latency_compensation_turn: 2}").find("apf.latency_compensation_turn"),
            std::string::npos);
  EXPECT_EQ(error("{predictive_avoidance: {horizon_s: 8, buffer_m: 20, aircraft: true, "
                  "aircraft_buffer_m: 5, cap_scale: 2, turn: true}}"),
            "accepted");
  const std::string horizon = error("{predictive_avoidance: {horizon_s: -1}}");
  EXPECT_NE(horizon.find("bad.yaml:3:"), std::string::npos) << horizon;
  EXPECT_NE(horizon.find("apf.predictive_avoidance.horizon_s"), std::string::npos) << horizon;
  EXPECT_NE(horizon.find("expected"), std::string::npos) << horizon;
  EXPECT_NE(error("{predictive_avoidance: {aircraft: 0.5}}")
                .find("apf.predictive_avoidance.aircraft: expected true, false, 0 or 1"),
            std::string::npos);
  EXPECT_NE(
      error("{predictive_avoidance: {cap_scale: 0.5}}").find("apf.predictive_avoidance.cap_scale"),
      std::string::npos);
  EXPECT_NE(error("{predictive_avoidance: {turn: 0.5}}")
                .find("apf.predictive_avoidance.turn: expected true, false, 0 or 1"),
            std::string::npos);
  EXPECT_NE(
      error("{predictive_avoidance: {buffer_m: -3}}").find("apf.predictive_avoidance.buffer_m"),
      std::string::npos);
  EXPECT_NE(error("{predictive_avoidance: {aircraft_buffer_m: -3}}")
                .find("apf.predictive_avoidance.aircraft_buffer_m"),
            std::string::npos);
  EXPECT_NE(error("{predictive_avoidance: {horizon: 8}}").find("apf.predictive_avoidance.horizon"),
            std::string::npos);
  EXPECT_NE(error("{predictive_avoidance: 8}").find("apf.predictive_avoidance"), std::string::npos);
}

}  // namespace
}  // namespace wingman
