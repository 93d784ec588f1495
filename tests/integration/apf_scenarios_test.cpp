// The paper's APF scenarios: Sect. VII.C (2D, no-fly zone) and Sect. VIII.B (3D, moving
// obstacle), each in the stencil-grid and the analytic guidance mode. Every threshold is
// stated next to its assertion.

#include <gtest/gtest.h>

#include "wingman/config.h"
#include "wingman/sim.h"

namespace wingman {
namespace {

ScenarioSpec Load(const std::string& name, GradientSolver solver) {
  ScenarioSpec s = LoadScenarioFile(std::string(WINGMAN_SOURCE_DIR) + "/configs/paper/" + name);
  s.apf.solver = solver;
  return s;
}

struct Flown {
  RunResult result;
  std::vector<double> t;
  std::vector<std::vector<TraceSample>> samples;
};

Flown Fly(const ScenarioSpec& s, int trace_every = 10) {
  Flown f;
  f.result = Simulate(s, Prepare(s), SimOptions{trace_every, std::nullopt},
                      [&](double t, const std::vector<TraceSample>& v) {
                        f.t.push_back(t);
                        f.samples.push_back(v);
                      });
  return f;
}

class PaperApf2d : public ::testing::TestWithParam<GradientSolver> {};

TEST_P(PaperApf2d, AvoidsTheNoFlyZoneAndReachesVicAndBox) {
  const Flown f = Fly(Load("apf-2d-nofly.yaml", GetParam()));
  const Metrics& m = f.result.metrics;
  ASSERT_EQ(f.result.status, RunStatus::kOk) << f.result.message;
  // Nobody enters the no-fly zone: not a single step inside, at least 100 m clear.
  ASSERT_EQ(m.no_fly_clearance.size(), 1u);
  EXPECT_EQ(m.no_fly_time_inside_s, 0.0);
  EXPECT_GE(m.no_fly_clearance[0].min_m, 100.0);
  // The vic (t = 5 s) within 30 s and the box (t = 120 s, during the second turn) within 75 s.
  ASSERT_EQ(m.formations.size(), 3u);
  ASSERT_EQ(m.formations[1].shape, "vic");
  ASSERT_TRUE(m.formations[1].reached_after_s.has_value());
  EXPECT_LE(*m.formations[1].reached_after_s, 30.0);
  ASSERT_EQ(m.formations[2].shape, "box");
  ASSERT_TRUE(m.formations[2].reached_after_s.has_value());
  EXPECT_LE(*m.formations[2].reached_after_s, 75.0);
  // No pair collides (5 m), and none comes closer than 10 m.
  EXPECT_EQ(m.collisions, 0);
  EXPECT_GE(m.min_separation.min_m, 10.0);
}

TEST_P(PaperApf2d, TheNoFlyZonePushesTheFormationToTheRight) {
  // Fig. 6b: "every aircraft moves right in order to avoid the no-fly zone". Between t = 60
  // and 100 s (turning west past the zone) each follower's mean offset from its slot, in the
  // leader frame, lies at least 20 m further right than in the same flight without the zone.
  auto mean_right_offsets = [&](bool with_zone) {
    ScenarioSpec s = Load("apf-2d-nofly.yaml", GetParam());
    if (!with_zone) s.world.no_fly_zones.clear();
    const Flown f = Fly(s);
    EXPECT_EQ(f.result.status, RunStatus::kOk);
    FormationShape vic;
    EXPECT_TRUE(MakeShape("vic", 4, 50, &vic));
    std::vector<double> out;
    for (int k = 1; k <= 4; ++k) {
      double sum = 0;
      int count = 0;
      for (std::size_t i = 0; i < f.t.size(); ++i) {
        if (f.t[i] < 60 || f.t[i] > 100) continue;
        const TraceSample& l = f.samples[i][0];
        const Vec2 d =
            RotateToHeading(l.psi_rad, (f.samples[i][k].pos_ned_m - l.pos_ned_m).head<2>());
        sum += d.y() - vic.slots[k - 1].y();
        ++count;
      }
      out.push_back(sum / count);
    }
    return out;
  };
  const std::vector<double> with = mean_right_offsets(true), without = mean_right_offsets(false);
  for (int k = 0; k < 4; ++k) {
    EXPECT_GE(with[k] - without[k], 20.0)
        << "F" << k + 1 << ": " << with[k] << " vs " << without[k];
  }
}

std::string SolverName(const ::testing::TestParamInfo<GradientSolver>& p) {
  return p.param == GradientSolver::kStencil ? "Stencil" : "Analytic";
}

INSTANTIATE_TEST_SUITE_P(Guidance, PaperApf2d,
                         ::testing::Values(GradientSolver::kStencil, GradientSolver::kAnalytic),
                         SolverName);

class PaperApf3d : public ::testing::TestWithParam<GradientSolver> {};

TEST_P(PaperApf3d, NearestFollowersAvoidTheMovingObstacleTheOthersAreUnaffected) {
  const ScenarioSpec s = Load("apf-3d-moving-obstacle.yaml", GetParam());
  const Flown with = Fly(s);
  ScenarioSpec clear = s;
  clear.world.obstacles.clear();
  const Flown without = Fly(clear);
  ASSERT_EQ(with.result.status, RunStatus::kOk) << with.result.message;
  const Metrics& m = with.result.metrics;
  // No aircraft touches the 30 m sphere.
  ASSERT_EQ(m.obstacle_clearance.size(), 1u);
  EXPECT_EQ(m.obstacle_collisions, 0);
  EXPECT_GT(m.obstacle_clearance[0].min_m, 0.0);
  // Without avoidance F1 would fly into it: the obstacle's track passes 20 m from F1's slot.
  double f1_nearest = 1e9;
  for (std::size_t i = 0; i < without.t.size(); ++i) {
    f1_nearest = std::min(
        f1_nearest, Clearance(s.world.obstacles[0], without.t[i], without.samples[i][1].pos_ned_m));
  }
  EXPECT_LT(f1_nearest, 0.0);
  // Until the turn (t < 20 s) F1 and F2, either side of the obstacle's track, leave their
  // slots by more than 5 m; F3 and F4, over 100 m away, stay within 0.5 m of where they fly
  // without the obstacle.
  for (int k = 1; k <= 4; ++k) {
    double dev = 0, off_slot = 0;
    for (std::size_t i = 0; i < with.t.size() && with.t[i] < 20.0; ++i) {
      dev = std::max(dev, (with.samples[i][k].pos_ned_m - without.samples[i][k].pos_ned_m).norm());
      off_slot = std::max(off_slot, with.samples[i][k].slot_error_m);
    }
    if (k <= 2) {
      EXPECT_GT(off_slot, 5.0) << "F" << k;
    } else {
      EXPECT_LT(dev, 0.5) << "F" << k;
    }
  }
}

TEST_P(PaperApf3d, ArrowAndLineAsternAreReachedAndKept) {
  const Flown f = Fly(Load("apf-3d-moving-obstacle.yaml", GetParam()));
  ASSERT_EQ(f.result.status, RunStatus::kOk) << f.result.message;
  const Metrics& m = f.result.metrics;
  ASSERT_EQ(m.formations.size(), 3u);
  // Arrow (t = 25 s, in the climbing turn) within 45 s; line astern (t = 70 s) within 50 s.
  ASSERT_TRUE(m.formations[1].reached_after_s.has_value());
  EXPECT_LE(*m.formations[1].reached_after_s, 45.0);
  ASSERT_TRUE(m.formations[2].reached_after_s.has_value());
  EXPECT_LE(*m.formations[2].reached_after_s, 50.0);
  // Kept through the flare: every follower within 5 m of its slot over the last 20 s, and
  // F1 about 20 m below the leader (its slot [-30, 0, -20] m).
  for (std::size_t i = 0; i < f.t.size(); ++i) {
    if (f.t[i] < 130) continue;
    for (int k = 1; k <= 4; ++k) EXPECT_LE(f.samples[i][k].slot_error_m, 5.0) << "F" << k;
  }
  const auto& last = f.samples.back();
  EXPECT_NEAR(last[0].pos_ned_m.z() - last[1].pos_ned_m.z(), -20.0, 5.0);
  EXPECT_EQ(m.collisions, 0);
  EXPECT_GE(m.min_separation.min_m, 10.0);
}

INSTANTIATE_TEST_SUITE_P(Guidance, PaperApf3d,
                         ::testing::Values(GradientSolver::kStencil, GradientSolver::kAnalytic),
                         SolverName);

TEST(ApfGuidance, AFollowerHeldOffItsSlotIsReportedStalledInALocalMinimum) {
  // An obstacle flying with the formation sits on F1's slot, F1 starts behind it: attraction
  // and repulsion balance about 50 m short of the slot, and with a 30 s window the run ends
  // with status stalled.
  const ScenarioSpec s = ParseScenario(R"(duration_s: 90
followers: 1
spacing_m: 100
initial_shape: line_astern
follower_initial: [{north_m: -200, east_m: 0, altitude_m: 3048, heading_deg: 0}]
formation_law: apf
stall: {time_s: 30}
world:
  obstacles:
    - {north_m: -100, east_m: 0, altitude_m: 3048, radius_m: 20, repulsive_radius_m: 60,
       velocity_ned_mps: [82.3111, 0, 0]}
)",
                                       "stall.yaml");
  const RunResult r = Simulate(s, Prepare(s));
  EXPECT_EQ(r.status, RunStatus::kStalled) << r.message;
  EXPECT_NE(r.message.find("F1 stalled in a local minimum"), std::string::npos) << r.message;
  EXPECT_LT(r.end_time_s, 60.0);  // detected after the 30 s window, not at the end
  // Its event: F1, from the start of the 30 s window to the detection that ended the run.
  ASSERT_FALSE(r.metrics.events.empty());
  const Event& stall = r.metrics.events.back();
  EXPECT_EQ(stall.kind, EventKind::kStall);
  EXPECT_EQ(stall.a, 1);
  EXPECT_NEAR(stall.duration_s, 30.0, 1.01);
  EXPECT_NEAR(stall.start_s + stall.duration_s, r.end_time_s, 1.01);
  ScenarioSpec off = s;
  off.stall.enabled = false;
  EXPECT_EQ(Simulate(off, Prepare(off)).status, RunStatus::kOk);
}

TEST(ApfGuidance, StencilAndFullGridFlyTheSameBits) {
  // The first 40 s of the 2D scenario (the vic forms) with both grid solvers.
  ScenarioSpec s = Load("apf-2d-nofly.yaml", GradientSolver::kStencil);
  s.duration_s = 40;
  ScenarioSpec full = s;
  full.apf.solver = GradientSolver::kFullGrid;
  const RunResult a = Simulate(s, Prepare(s)), b = Simulate(full, Prepare(full));
  ASSERT_EQ(a.status, RunStatus::kOk);
  EXPECT_EQ(a.metrics.rms_formation_error_m, b.metrics.rms_formation_error_m);
  EXPECT_EQ(a.metrics.min_separation.min_m, b.metrics.min_separation.min_m);
  EXPECT_EQ(a.metrics.no_fly_clearance[0].min_m, b.metrics.no_fly_clearance[0].min_m);
  for (std::size_t i = 0; i < a.metrics.pairs.size(); ++i) {
    EXPECT_EQ(a.metrics.pairs[i].min_m, b.metrics.pairs[i].min_m);
  }
}

}  // namespace
}  // namespace wingman
