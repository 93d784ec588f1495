// The aircraft stage on every SIMD path this machine runs (wingman/simd.h) against the scalar
// path, bit for bit at every step: eleven aircraft with different manoeuvres, gains, bank
// offsets and drifts (so that every width has a partial block, and AVX-512 two blocks), one
// of them non-finite from the start, which must not disturb its neighbours.

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <bit>
#include <cmath>
#include <cstdint>
#include <set>
#include <string>
#include <utility>
#include <vector>

#include "lanes/guidance_stage.h"
#include "lanes/near_stage.h"
#include "wingman/config.h"
#include "wingman/formation.h"
#include "wingman/leader.h"
#include "wingman/math.h"
#include "wingman/random.h"
#include "wingman/sim.h"
#include "wingman/simd.h"

namespace wingman {
namespace {

constexpr int kAircraft = 11;
constexpr int kSteps = 3000;

// Same bits, or both NaN (a NaN's payload is not a result).
bool Same(double a, double b) {
  return std::bit_cast<std::uint64_t>(a) == std::bit_cast<std::uint64_t>(b) ||
         (std::isnan(a) && std::isnan(b));
}

struct Flight {
  std::vector<AircraftLoop> loops;
  std::vector<std::vector<double>> trace;  // per step: every lane's state, condition, outputs
};

// The load floor of lane i at step k with `floors` (all lanes but lane 3): 1, 1.02 or 1.04 g,
// changing every 100 steps, so that level flight falls below it and turns rise above it.
double FloorOf(int i, int k) { return 1.0 + 0.02 * ((k / 100 + i) % 3); }

Flight Fly(const ScenarioSpec& s, const PreparedPlant& plant, SimdPath path, bool floors = false) {
  const AirframeParams& p = s.airframe;
  std::vector<AircraftLoop> a(kAircraft);
  std::vector<AutopilotTargets> t(kAircraft);
  std::vector<AutopilotGains> gains(kAircraft, s.autopilot);
  std::vector<AircraftStepMetrics> m(kAircraft);
  std::vector<AircraftLane> lanes(kAircraft);
  for (int i = 0; i < kAircraft; ++i) {
    a[i].x.pos_ned_m = Vec3(50.0 * i, -20.0 * i, -3048 - 10.0 * i);
    a[i].x.lat[4] = Deg(15 * i);
    a[i].x.lon[0] = 0.5 * i - 2;
    if (i == 7) a[i].x.lon[1] = std::numeric_limits<double>::quiet_NaN();
    a[i].f = Condition(p, a[i].x);
    t[i] = HoldCurrent(p, a[i].x);
    gains[i].heading.out_max = Deg(20 + 3 * i);
    gains[i].heading.out_min = -gains[i].heading.out_max;
    lanes[i].loop = &a[i];
    lanes[i].autopilot = &gains[i];
    lanes[i].targets = &t[i];
    lanes[i].metrics = &m[i];
  }
  // Leader-frame lanes: sin and cos of psi at t + dt (i % 3 != 2), of theta and phi too
  // (i % 3 == 0); the others' entries stay as set.
  constexpr double kUntouched = 7.0;
  std::vector<std::array<double, 6>> frame(kAircraft);
  for (int i = 0; i < kAircraft; ++i) {
    frame[i].fill(kUntouched);
    if (i % 3 != 2) lanes[i].frame = frame[i].data();
    lanes[i].frame_attitude = i % 3 == 0;
  }
  std::vector<double> floor(kAircraft);
  for (int i = 0; floors && i < kAircraft; ++i) {
    if (i != 3) lanes[i].load_floor = &floor[i];
  }
  AircraftStage stage(s, plant, path);
  stage.Bind(lanes);
  for (int i = 0; i < kAircraft; ++i) lanes[i].SetDrift(Vec3(0.3 * i, -0.2 * i, 0.05 * i));
  Flight out;
  for (int k = 0; k < kSteps; ++k) {
    for (int i = 0; i < kAircraft; ++i) {
      floor[i] = FloorOf(i, k);
      if (lanes[i].load_floor) lanes[i].SetLoadFloor(floor[i]);
      ManoeuvreCommand c;
      if (k == 10 * i) {  // a turn, alternately climbing and descending
        c.mode = FlightMode::kHeadingVariableAltitude;
        c.heading_rad = Deg(40.0 * i - 180);
        c.turn = i % 2 ? TurnDirection::kLeft : TurnDirection::kRight;
        c.vertical_speed_mps = i % 2 ? 5.0 : -4.0;
        t[i] = ApplyCommand(p, a[i].x, t[i], c);
      } else if (k == 1200 + 50 * i) {  // an altitude capture
        c.mode = FlightMode::kReachAltitude;
        c.altitude_m = 3000 + 20.0 * i;
        t[i] = ApplyCommand(p, a[i].x, t[i], c);
      } else if (k == 2000 + 30 * i) {  // a speed change, then a sideslip
        c.mode = FlightMode::kSpeedConstantAltitude;
        c.speed_mps = p.trim.speed_mps + (i % 3 - 1) * 10.0;
        t[i] = ApplyCommand(p, a[i].x, t[i], c);
      } else if (k == 2500 + 20 * i && i % 2 == 0) {
        c.mode = FlightMode::kSideslipConstantAltitude;
        c.sideslip_rad = Deg(3);
        t[i] = ApplyCommand(p, a[i].x, t[i], c);
      }
      lanes[i].SetTargets(t[i], k > 500 ? Deg(2) * std::sin(0.01 * k + i) : 0.0);
    }
    stage.Step(k + 1 < kSteps);
    for (int i = 0; k + 1 < kSteps && i < kAircraft; ++i) {
      double want[6] = {kUntouched, kUntouched, kUntouched, kUntouched, kUntouched, kUntouched};
      if (i % 3 != 2) math::SinCos(a[i].f.psi_rad, &want[0], &want[1]);
      if (i % 3 == 0) {
        math::SinCos(a[i].f.theta_rad, &want[2], &want[3]);
        math::SinCos(a[i].f.phi_rad, &want[4], &want[5]);
      }
      for (int j = 0; j < 6; ++j) {
        EXPECT_TRUE(Same(frame[i][j], want[j])) << "step " << k << ", aircraft " << i << ", " << j;
      }
    }
    std::vector<double> row;
    for (int i = 0; i < kAircraft; ++i) {
      const AircraftLoop& c = a[i];
      for (int j = 0; j < 4; ++j) row.push_back(c.x.lon[j]);
      for (int j = 0; j < 5; ++j) row.push_back(c.x.lat[j]);
      for (int j = 0; j < 3; ++j) row.push_back(c.x.pos_ned_m[j]);
      for (double v :
           {c.f.speed_mps, c.f.gamma_rad, c.f.course_rad, c.f.cos_gamma, c.f.vel_ned_mps[0],
            c.f.vel_ned_mps[1], c.f.vel_ned_mps[2], c.f.altitude_m, c.ap.theta_rad, c.ap.phi_rad,
            c.ap.beta_rad, c.ap.speed_mps, c.u.elevator_rad, c.u.throttle, c.u.aileron_rad,
            c.u.rudder_rad, m[i].bank_rad, m[i].load_factor}) {
        row.push_back(v);
      }
      row.push_back(m[i].saturated);
      row.push_back(m[i].inside);
    }
    out.trace.push_back(std::move(row));
  }
  stage.Sync();
  out.loops = a;
  return out;
}

TEST(Lanes, EveryPathStepsTheScalarPathsBits) {
  const ScenarioSpec s =
      LoadScenarioFile(std::string(WINGMAN_SOURCE_DIR) + "/configs/paper/pid-formation.yaml");
  const PreparedPlant plant = Prepare(s);
  const Flight scalar = Fly(s, plant, SimdPath::kScalar);
  // The flight must exercise what the lanes select between.
  int saturated = 0, finite_at_end = 0;
  for (const std::vector<double>& row : scalar.trace) {
    for (int i = 0; i < kAircraft; ++i) saturated += row[i * 32 + 30] == 1.0;
  }
  for (const AircraftLoop& c : scalar.loops) finite_at_end += std::isfinite(c.x.pos_ned_m.x());
  EXPECT_GT(saturated, 100);
  EXPECT_EQ(finite_at_end, kAircraft - 1);  // the NaN aircraft stays NaN, the others fly
  ASSERT_EQ(scalar.trace.front().size(), 32u * kAircraft);

  std::vector<SimdPath> paths = SupportedSimdPaths();
  ASSERT_GE(paths.size(), 2u);
  for (SimdPath path : paths) {
    if (path == SimdPath::kScalar) continue;
    SCOPED_TRACE(SimdPathName(path));
    const Flight f = Fly(s, plant, path);
    for (int k = 0; k < kSteps; ++k) {
      for (std::size_t j = 0; j < f.trace[k].size(); ++j) {
        ASSERT_TRUE(Same(f.trace[k][j], scalar.trace[k][j]))
            << "step " << k << ", aircraft " << j / 32 << ", value " << j % 32 << ": "
            << f.trace[k][j] << " vs " << scalar.trace[k][j];
      }
    }
    for (int i = 0; i < kAircraft; ++i) {
      const AircraftLoop &a = f.loops[i], &b = scalar.loops[i];
      for (const auto& [x, y] :
           {std::pair{&a.autopilot.altitude, &b.autopilot.altitude},
            std::pair{&a.autopilot.vertical_speed, &b.autopilot.vertical_speed},
            std::pair{&a.autopilot.heading, &b.autopilot.heading}}) {
        EXPECT_TRUE(Same(x->integral, y->integral));
        EXPECT_TRUE(Same(x->filtered_derivative, y->filtered_derivative));
        EXPECT_TRUE(Same(x->last_error, y->last_error));
        EXPECT_EQ(x->primed, y->primed);
      }
      EXPECT_TRUE(Same(a.inner.int_theta, b.inner.int_theta));
      EXPECT_TRUE(Same(a.inner.int_speed, b.inner.int_speed));
      EXPECT_TRUE(Same(a.inner.int_beta, b.inner.int_beta));
      EXPECT_TRUE(Same(a.inner.int_phi, b.inner.int_phi));
    }
  }
}

// A load floor (AircraftLane::load_floor, the run's peak so far in Simulate) changes nothing
// but the load factors surely below it, which read NaN, on every path and whatever the lanes'
// neighbours (lane 3 has no floor).
TEST(Lanes, ALoadFloorLeavesOnlyLoadFactorsBelowItUnworkedOut) {
  const ScenarioSpec s =
      LoadScenarioFile(std::string(WINGMAN_SOURCE_DIR) + "/configs/paper/pid-formation.yaml");
  const PreparedPlant plant = Prepare(s);
  const Flight exact = Fly(s, plant, SimdPath::kScalar);
  const Flight scalar = Fly(s, plant, SimdPath::kScalar, true);
  for (SimdPath path : SupportedSimdPaths()) {
    SCOPED_TRACE(SimdPathName(path));
    const Flight f = Fly(s, plant, path, true);
    int skipped = 0, kept = 0;
    for (int k = 0; k < kSteps; ++k) {
      for (std::size_t j = 0; j < f.trace[k].size(); ++j) {
        const int i = static_cast<int>(j / 32);
        ASSERT_TRUE(Same(f.trace[k][j], scalar.trace[k][j]))
            << "step " << k << ", aircraft " << i << ", value " << j % 32;
        const double want = exact.trace[k][j];
        if (j % 32 == 29 && std::isnan(f.trace[k][j]) && !std::isnan(want)) {
          ASSERT_NE(i, 3) << "step " << k;
          ASSERT_LT(want, FloorOf(i, k)) << "step " << k << ", aircraft " << i;
          ++skipped;
          continue;
        }
        if (j % 32 == 29 && i != 3 && want >= FloorOf(i, k)) ++kept;
        ASSERT_TRUE(Same(f.trace[k][j], want))
            << "step " << k << ", aircraft " << i << ", value " << j % 32;
      }
    }
    EXPECT_GT(skipped, 1000);
    EXPECT_GT(kept, 1000);
  }
}

TEST(Lanes, SimdPathsParseAndRefuseWhatTheyCannotRun) {
  EXPECT_EQ(ParseSimdPath("avx2"), SimdPath::kAvx2);
  EXPECT_EQ(ParseSimdPath("scalar"), SimdPath::kScalar);
  EXPECT_FALSE(ParseSimdPath("avx"));
  EXPECT_FALSE(ParseSimdPath(""));
  EXPECT_TRUE(SimdPathSupported(SimdPath::kSse2));
  EXPECT_EQ(SimdLanes(SimdPath::kAvx512), 8);
  const SimdPath active = ActiveSimdPath();
  EXPECT_TRUE(SimdPathSupported(active));
  if (!SimdPathSupported(SimdPath::kAvx512)) {
    EXPECT_THROW(SetSimdPath(SimdPath::kAvx512), std::invalid_argument);
  }
  SetSimdPath(SimdPath::kScalar);
  EXPECT_EQ(ActiveSimdPath(), SimdPath::kScalar);
  SetSimdPath(active);
}

}  // namespace
}  // namespace wingman

namespace wingman {
namespace {

// The APF followers' formation control in the aircraft stage (AircraftLane::formation) against
// UpdateApfControl then StepAircraft, follower by follower, on every path: eleven followers
// with headings and leader headings far apart (WrapPi's out-of-range lanes), both the 2D
// (height PID) and 3D forms, some lanes out of formation for a while (their own targets, in
// the same blocks) and one formation memory reset mid-flight.
TEST(Lanes, FormationControlInTheStageIsUpdateApfControlThenStepAircraft) {
  constexpr int kFollowers = 11;
  for (bool planar : {true, false}) {
    ScenarioSpec s =
        LoadScenarioFile(std::string(WINGMAN_SOURCE_DIR) + "/configs/paper/pid-formation.yaml");
    s.apf.planar = planar;
    s.apf.control.height.kd = 0.2;  // not the default: the stage must take the scenario's gains
    const PreparedPlant plant = Prepare(s);
    const ApfControlGains& g = s.apf.control;
    const AirframeParams& p = s.airframe;
    for (SimdPath path : SupportedSimdPaths()) {
      SCOPED_TRACE(std::string(SimdPathName(path)) + (planar ? " 2D" : " 3D"));
      std::vector<AircraftLoop> loop(kFollowers), ref(kFollowers);
      std::vector<ApfCommand> cmd(kFollowers);
      std::vector<AutopilotTargets> targets(kFollowers), own(kFollowers), ref_t(kFollowers);
      std::vector<ApfControlMemory> mem(kFollowers), ref_mem(kFollowers);
      std::vector<AircraftStepMetrics> m(kFollowers);
      std::vector<AircraftLane> lanes(kFollowers);
      LeaderData leader;
      for (int k = 0; k < kFollowers; ++k) {
        loop[k].x.pos_ned_m = Vec3(10.0 * k, -5.0 * k, -2990 - k);
        loop[k].x.lat[4] = 1.1 * k - 6;  // heading, far from the leader's at times
        loop[k].f = Condition(p, loop[k].x);
        ref[k] = loop[k];
        own[k] = HoldCurrent(p, loop[k].x);
        lanes[k].loop = &loop[k];
        lanes[k].autopilot = &s.autopilot;
        lanes[k].targets = &targets[k];
        lanes[k].metrics = &m[k];
        lanes[k].formation_memory = &mem[k];
      }
      auto drift = [](int k) { return Vec3(0.1 * k, -0.2, 0.0); };
      AircraftStage stage(s, plant, path);
      stage.Bind(lanes);
      for (int k = 0; k < kFollowers; ++k) lanes[k].SetDrift(drift(k));
      for (int step = 0; step < 300; ++step) {
        leader.heading_rad = 0.05 * step - 4;  // through +-pi and beyond
        leader.speed_mps = 80 + 0.01 * step;
        leader.vertical_speed_mps = 0.5 * std::sin(0.1 * step);
        leader.pos_ned_m = Vec3(step, 2.0 * step, -3000 - 0.1 * step);
        leader.vel_ned_mps = Vec3(80, 3, -0.5);
        for (int k = 0; k < kFollowers; ++k) {
          cmd[k].forward_mps = std::sin(0.07 * step + k);
          cmd[k].lateral_mps = std::cos(0.05 * step - k);
          cmd[k].up_mps = 0.2 * k;
          const bool formation = !(k % 4 == 1 && step >= 100 && step < 200);
          const Vec3 ground = ref[k].f.vel_ned_mps + Vec3(0.5, -0.3, 0.0);
          if (formation) {
            lanes[k].SetFormation(cmd[k], leader, ground.head<2>(), 5.0 * k - 20);
          } else {
            lanes[k].SetTargets(own[k], 0.0);
          }
          if (k == 3 && step == 150) {
            lanes[k].ResetFormationMemory();
            ref_mem[k] = {};
          }
          targets[k] = own[k];
          // The reference: the formation control, then the aircraft-step, one follower alone.
          AutopilotTargets t = own[k];
          double bank = 0.0;
          if (formation) {
            const ApfControlStep r =
                UpdateApfControl(g, ref_mem[k], cmd[k], leader, ref[k].x.pos_ned_m, ground,
                                 ref[k].f.psi_rad, 5.0 * k - 20, planar, 0.01);
            ref_mem[k] = r.memory;
            t = r.targets;
            bank = r.bank_offset_rad;
          }
          static_cast<void>(StepAircraft(s, plant, s.autopilot, t, bank, drift(k), true, &ref[k]));
          ref_t[k] = t;
        }
        stage.Step(true);
        for (int k = 0; k < kFollowers; ++k) {
          const bool formation = lanes[k].formation;
          if (formation) {  // written back at this traced step
            ASSERT_TRUE(Same(targets[k].heading_rad, ref_t[k].heading_rad)) << step << " " << k;
            ASSERT_TRUE(Same(targets[k].speed_mps, ref_t[k].speed_mps)) << step << " " << k;
            ASSERT_TRUE(Same(targets[k].vertical_speed_mps, ref_t[k].vertical_speed_mps));
            ASSERT_EQ(targets[k].hold_altitude, ref_t[k].hold_altitude);
            ASSERT_TRUE(Same(targets[k].sideslip_rad, ref_t[k].sideslip_rad));
          }
          for (int j = 0; j < 5; ++j) ASSERT_TRUE(Same(loop[k].x.lat[j], ref[k].x.lat[j])) << step;
          for (int j = 0; j < 4; ++j) ASSERT_TRUE(Same(loop[k].x.lon[j], ref[k].x.lon[j])) << step;
          for (int j = 0; j < 3; ++j) {
            ASSERT_TRUE(Same(loop[k].x.pos_ned_m[j], ref[k].x.pos_ned_m[j])) << step << " " << k;
          }
          ASSERT_TRUE(Same(loop[k].u.aileron_rad, ref[k].u.aileron_rad)) << step << " " << k;
          own[k] = HoldCurrent(p, ref[k].x);
        }
      }
      stage.Sync();
      for (int k = 0; k < kFollowers; ++k) {
        for (const auto& [x, y] : {std::pair{&mem[k].lateral, &ref_mem[k].lateral},
                                   std::pair{&mem[k].forward, &ref_mem[k].forward},
                                   std::pair{&mem[k].height, &ref_mem[k].height}}) {
          EXPECT_TRUE(Same(x->integral, y->integral)) << k;
          EXPECT_TRUE(Same(x->filtered_derivative, y->filtered_derivative)) << k;
          EXPECT_TRUE(Same(x->last_error, y->last_error)) << k;
          EXPECT_EQ(x->primed, y->primed) << k;
        }
      }
      // The flight exercised the height PID in 2D only, and the wrap: some heading target
      // differs from the leader's heading by 2 pi.
      EXPECT_EQ(ref_mem[0].height.primed, planar);
      bool wrapped = false;
      for (int k = 0; k < kFollowers; ++k) {
        wrapped = wrapped || std::abs(ref_t[k].heading_rad - leader.heading_rad) > 6;
      }
      EXPECT_TRUE(wrapped);
    }
  }
}

// Runs side by side (SimulateBatch): each run's result is the run's flown alone, bit for bit, on
// every path, with runs leaving the batch as they end (step budgets of their own here) and
// different disturbances, seeds and laws.
void ExpectSameRun(const RunResult& a, const RunResult& b) {
  EXPECT_EQ(a.status, b.status);
  EXPECT_EQ(a.message, b.message);
  EXPECT_EQ(a.steps, b.steps);
  const Metrics &x = a.metrics, &y = b.metrics;
  EXPECT_TRUE(Same(x.rms_formation_error_m, y.rms_formation_error_m));
  EXPECT_TRUE(Same(x.peak_bank_rad, y.peak_bank_rad));
  EXPECT_TRUE(Same(x.peak_load_factor, y.peak_load_factor));
  EXPECT_TRUE(Same(x.saturation_fraction, y.saturation_fraction));
  ASSERT_EQ(x.pairs.size(), y.pairs.size());
  for (std::size_t i = 0; i < x.pairs.size(); ++i) {
    EXPECT_TRUE(Same(x.pairs[i].min_m, y.pairs[i].min_m));
    EXPECT_TRUE(Same(x.pairs[i].time_s, y.pairs[i].time_s));
  }
  ASSERT_EQ(x.clearances.size(), y.clearances.size());
  for (std::size_t i = 0; i < x.clearances.size(); ++i) {
    EXPECT_TRUE(Same(x.clearances[i].min_m, y.clearances[i].min_m));
    EXPECT_TRUE(Same(x.clearances[i].time_s, y.clearances[i].time_s));
    EXPECT_TRUE(Same(x.clearances[i].inside_s, y.clearances[i].inside_s));
  }
  // The runs' world metrics: the least over the followers (who, how close, when), the deepest
  // incursion, the time inside.
  auto same_least = [](const ObjectClearance& u, const ObjectClearance& v) {
    return u.aircraft == v.aircraft && Same(u.min_m, v.min_m) && Same(u.time_s, v.time_s);
  };
  ASSERT_EQ(x.no_fly_clearance.size(), y.no_fly_clearance.size());
  for (std::size_t i = 0; i < x.no_fly_clearance.size(); ++i) {
    EXPECT_TRUE(same_least(x.no_fly_clearance[i], y.no_fly_clearance[i]));
  }
  ASSERT_EQ(x.obstacle_clearance.size(), y.obstacle_clearance.size());
  for (std::size_t i = 0; i < x.obstacle_clearance.size(); ++i) {
    EXPECT_TRUE(same_least(x.obstacle_clearance[i], y.obstacle_clearance[i]));
  }
  EXPECT_TRUE(same_least(x.no_fly_deepest, y.no_fly_deepest));
  EXPECT_TRUE(Same(x.no_fly_time_inside_s, y.no_fly_time_inside_s));
  EXPECT_EQ(x.collisions, y.collisions);
  ASSERT_EQ(x.events.size(), y.events.size());
  for (std::size_t i = 0; i < x.events.size(); ++i) {
    EXPECT_EQ(x.events[i].kind, y.events[i].kind);
    EXPECT_TRUE(Same(x.events[i].start_s, y.events[i].start_s));
    EXPECT_TRUE(Same(x.events[i].worst, y.events[i].worst));
    EXPECT_TRUE(Same(x.events[i].duration_s, y.events[i].duration_s));
    for (int k = 0; k < 3; ++k) {
      EXPECT_TRUE(Same(x.events[i].where_ned_m[k], y.events[i].where_ned_m[k]));
    }
  }
  ASSERT_EQ(x.formations.size(), y.formations.size());
  for (std::size_t i = 0; i < x.formations.size(); ++i) {
    EXPECT_EQ(x.formations[i].reached_after_s, y.formations[i].reached_after_s);
  }
}

TEST(Lanes, RunsSideBySideAreTheRunsAlone) {
  for (const char* file : {"apf-2d-nofly.yaml", "apf-2d-nofly-route.yaml", "pid-formation.yaml",
                           "apf-3d-moving-obstacle.yaml"}) {
    ScenarioSpec base =
        LoadScenarioFile(std::string(WINGMAN_SOURCE_DIR) + "/configs/paper/" + file);
    base.duration_s = 60;
    base.disturbances.turbulence_sd_mps = 0.5;
    base.disturbances.position_noise_m = 0.5;
    base.disturbances.dropout_probability = 0.1;
    const PreparedPlant plant = Prepare(base);
    // More than a block of runs: 58 aircraft, 46 followers. From step 3333 on, when run 9
    // leaves, eight alike runs fly on: the world metrics run in lanes (NearStage).
    constexpr int kRuns = 12;
    std::vector<ScenarioSpec> specs(kRuns, base);
    std::vector<BatchRun> batch(kRuns);
    for (int k = 0; k < kRuns; ++k) {
      specs[k].random_run = k;
      batch[k].spec = &specs[k];
      batch[k].options.max_steps = k % 3 == 0 ? 1000 * (k + 1) / 3 : 0;  // 0 (none), 1333, ...
      // A budget meant as none: times the batch's size it is past the clock's range.
      if (k % 3 == 1) batch[k].options.wall_budget_s = 2e9;
    }
    // Runs 6 to 11 fly through a zone of their own near the leader's track from about 30 s on
    // (events, time inside, the least over the followers and the deepest incursion, in the
    // world stage from step 3333), run 11's with its ceiling under the formation (slant and
    // vertical clearances).
    if (!base.world.no_fly_zones.empty()) {
      for (int k = 6; k < kRuns; ++k) {
        NoFlyZone& z = specs[k].world.no_fly_zones[0];
        z.centre_ne_m = {3300.0 + 10 * k, -600.0};
        z.radius_m = 700;
      }
      specs[11].world.no_fly_zones[0].ceiling_m = 3040;
    }
    // Run 9 flies two followers fewer: the stage's aircraft-major lanes are then uneven.
    specs[9].followers -= 2;
    specs[9].follower_init.resize(specs[9].followers);
    // Run 4's followers leave formation at the step at which run 3 leaves the batch (its step
    // budget ends it there, before guidance: the stage rebinds), and rejoin at run 6's.
    for (const auto& [step, mode] :
         {std::pair{1333, FollowerMode::kAutonomous}, std::pair{2333, FollowerMode::kFormation}}) {
      ScheduleEntry e;
      e.time_s = step * base.dt_s;
      e.follower_mode = mode;
      specs[4].schedule.push_back(e);
    }
    std::stable_sort(
        specs[4].schedule.begin(), specs[4].schedule.end(),
        [](const ScheduleEntry& a, const ScheduleEntry& b) { return a.time_s < b.time_s; });
    ASSERT_TRUE(FlyTogether(specs[0], specs[1], plant));
    for (SimdPath path : SupportedSimdPaths()) {
      SCOPED_TRACE(std::string(SimdPathName(path)) + " " + file);
      const SimdPath before = ActiveSimdPath();
      SetSimdPath(path);
      SimulateBatch(batch, plant);
      std::set<long> ends;
      for (int k = 0; k < kRuns; ++k) {
        SCOPED_TRACE(k);
        ASSERT_TRUE(batch[k].result) << batch[k].error;
        ExpectSameRun(Simulate(specs[k], plant, batch[k].options), *batch[k].result);
        ends.insert(batch[k].result->steps);
      }
      EXPECT_GE(ends.size(), 3u);  // runs left the batch at different steps
      SetSimdPath(before);
    }
  }
}

// The world stage (NearStage) against each run's own checks, run by run with the scalar laws,
// on every path: eight runs of three aircraft wandering about a zone each (one under its
// ceiling, one above its floor), through it, far from it, one of them with a NaN position,
// every pair closing and opening, with state carried from step to step in the stage's rows.
TEST(Lanes, TheWorldStageRunsEachRunsOwnChecks) {
  const ScenarioSpec s =
      LoadScenarioFile(std::string(WINGMAN_SOURCE_DIR) + "/configs/paper/apf-2d-nofly.yaml");
  const PreparedPlant plant = Prepare(s);
  constexpr int kRuns = NearStage::kRuns, kCraft = 3, kPairs = 3, kChecks = kPairs + kCraft;
  const std::vector<std::pair<int, int>> pairs = {{0, 1}, {0, 2}, {1, 2}};
  constexpr double kInf = std::numeric_limits<double>::infinity();
  struct Run {  // one run's state, as its WorldMetrics keeps it alone
    double unchanged_sq[kChecks], least[kChecks], when[kChecks], inside[kChecks];
    double zone_least = kInf, zone_who = 0, zone_when = 0;
    laws::ZoneShape<double> zone;
    double sep;
  };
  for (SimdPath path : SupportedSimdPaths()) {
    SCOPED_TRACE(SimdPathName(path));
    std::vector<AircraftLoop> loops(kRuns * kCraft);
    std::vector<AircraftLane> lanes(kRuns * kCraft);
    for (std::size_t j = 0; j < lanes.size(); ++j) lanes[j].loop = &loops[j];
    AircraftStage stage(s, plant, path);
    NearStage near;
    near.Bind(kCraft, pairs, 1);
    std::vector<Run> runs(kRuns);
    for (int l = 0; l < kRuns; ++l) {
      Run& r = runs[l];
      for (int k = 0; k < kChecks; ++k) {
        r.unchanged_sq[k] = kInf, r.least[k] = kInf, r.when[k] = 0, r.inside[k] = 0;
      }
      r.zone = {1000.0 + 50 * l, -200.0 * l, 300.0 + 10 * l, -kInf, kInf};
      if (l == 5) r.zone.ceiling = 3000;  // the aircraft fly at 3 048 m and above
      if (l == 6) r.zone.floor = 3100;
      r.sep = 15.0 + l;
      *near.Sep(l) = r.sep;
      const double g[5] = {r.zone.north, r.zone.east, r.zone.radius, r.zone.floor, r.zone.ceiling};
      for (int j = 0; j < 5; ++j) near.Zone(l, 0)[j * kRuns] = g[j];
      const double z[3] = {r.zone_least, r.zone_who, r.zone_when};
      for (int j = 0; j < 3; ++j) near.ZoneLeast(l, 0)[j * kRuns] = z[j];
      for (int k = 0; k < kChecks; ++k) {
        near.UnchangedBeyondSq(l)[k * kRuns] = kInf, near.Least(l)[k * kRuns] = kInf;
        near.When(l)[k * kRuns] = 0, near.Inside(l)[k * kRuns] = 0;
      }
    }
    int looked = 0, inside = 0, within = 0;
    for (int step = 0; step < 400; ++step) {
      const double t = 0.01 * step;
      // Aircraft i of run l (lane i * kRuns + l, aircraft-major): on a path across its zone.
      for (int l = 0; l < kRuns; ++l) {
        const Run& r = runs[l];
        for (int i = 0; i < kCraft; ++i) {
          const double a = 0.002 * step * (1 + i) + 0.7 * l;
          Vec3& p = loops[i * kRuns + l].x.pos_ned_m;
          // The aircraft 0 to 35 m apart, closing and opening (under and over the runs' limits).
          const double apart = 12 * i * (1 + std::sin(0.03 * step + l));
          p = Vec3(r.zone.north + (500 - 2.5 * step) * std::cos(a) + apart,
                   r.zone.east + 400 * std::sin(3 * a) - 0.5 * apart, -3048.0 - 2 * i - 0.1 * step);
          if (l == 3 && i == 1 && step > 200) p.x() = std::numeric_limits<double>::quiet_NaN();
        }
      }
      stage.Bind(lanes);  // the positions at t into the blocks
      near.Run(stage, t, 0.01, step < 399);
      for (int l = 0; l < kRuns; ++l) {
        SCOPED_TRACE(l);
        Run& r = runs[l];
        std::uint64_t look = 0;
        auto pos = [&](int i) { return loops[i * kRuns + l].x.pos_ned_m; };
        for (int q = 0; q < kPairs; ++q) {
          const double d2 = (pos(pairs[q].first) - pos(pairs[q].second)).squaredNorm();
          if (laws::PairCheck<double>(d2, r.sep, t, &r.least[q], &r.when[q], &r.unchanged_sq[q])) {
            look |= std::uint64_t{1} << q;
            // The run's attend part: an event open while within the limit keeps the check's
            // threshold at +inf (the stage must carry it), else UnchangedBeyondSq of max(least,
            // sep).
            const double reach = std::max(r.least[q], r.sep);
            r.unchanged_sq[q] = std::sqrt(d2) < r.sep ? kInf : reach * reach * (1 + 1e-9);
          }
        }
        for (int i = 0; i < kCraft; ++i) {
          const int k = kPairs + i;
          double c = 0;
          bool near_check = false;
          const Vec3 p = pos(i);
          if (laws::ZoneCheck<double>(p.data(), r.zone, t, 0.01, step < 399, &r.least[k],
                                      &r.when[k], &r.inside[k], &r.unchanged_sq[k], &c,
                                      &near_check)) {
            look |= std::uint64_t{1} << k;
          }
          if (i > 0) {
            laws::LeastOf<double>(near_check, c, i, t, &r.zone_least, &r.zone_who, &r.zone_when);
          }
        }
        EXPECT_EQ(*near.Look(l), look) << "step " << step;
        for (int k = 0; k < kChecks; ++k) {
          EXPECT_TRUE(Same(near.Least(l)[k * kRuns], r.least[k])) << step << " check " << k;
          EXPECT_TRUE(Same(near.When(l)[k * kRuns], r.when[k])) << step << " check " << k;
          EXPECT_TRUE(Same(near.Inside(l)[k * kRuns], r.inside[k])) << step << " check " << k;
          if (k < kPairs && (look >> k & 1)) {  // the attend part's threshold, as the run's
            const double b = near.UnchangedBeyondSq(l)[k * kRuns];
            near.UnchangedBeyondSq(l)[k * kRuns] = r.unchanged_sq[k];
            if (r.unchanged_sq[k] != kInf) {
              EXPECT_TRUE(Same(b, r.unchanged_sq[k])) << step << " pair " << k;
            }
          } else {
            EXPECT_TRUE(Same(near.UnchangedBeyondSq(l)[k * kRuns], r.unchanged_sq[k]))
                << step << " check " << k;
          }
        }
        const double* z = near.ZoneLeast(l, 0);
        EXPECT_TRUE(Same(z[0], r.zone_least) && Same(z[kRuns], r.zone_who) &&
                    Same(z[2 * kRuns], r.zone_when))
            << "step " << step;
        looked += std::popcount(look);
        for (int q = 0; q < kPairs; ++q) within += r.least[q] < r.sep;
        inside += r.inside[kPairs] > 0 || r.inside[kPairs + 1] > 0 || r.inside[kPairs + 2] > 0;
      }
    }
    EXPECT_GT(looked, 100);  // the checks looked at, and some went inside their zones
    EXPECT_GT(inside, 100);
    EXPECT_GT(within, 100);  // and pairs came under their separation limits
    stage.Bind({});
  }
}

// The leader's pilot in lanes (PilotStage) against LeaderHeadingTarget leader by leader, on
// every path: route and track leaders side by side, winds that no heading can beat, cross-track
// errors past the intercept cap, headings far from the ordered course (WrapPi's slow lanes).
TEST(Lanes, PilotInLanesIsLeaderHeadingTargetBitForBit) {
  constexpr int kLeaders = 11;
  LeaderGuidance route;
  route.mode = LeaderGuidanceMode::kRoute;
  route.waypoints_ne_m = {Vec2(6000, 0), Vec2(6000, 6000), Vec2(0, 6000), Vec2(-3000, -2000)};
  route.capture_distance_m = 400;
  route.turn_lead_s = 2;
  LeaderGuidance track = route;
  track.mode = LeaderGuidanceMode::kTrack;
  for (SimdPath path : SupportedSimdPaths()) {
    SCOPED_TRACE(SimdPathName(path));
    PilotStage stage(path);
    std::vector<LeaderPilotMemory> mem(kLeaders), ref(kLeaders);
    std::vector<double> got(kLeaders);
    for (int step = 0; step < 400; ++step) {
      std::vector<PilotLane> lanes;
      std::vector<double> want;
      for (int k = 0; k < kLeaders; ++k) {
        const LeaderGuidance& g = k % 3 == 2 ? track : route;
        mem[k].course_rad = ref[k].course_rad = 0.3 * k - 1.5 + 0.01 * step;
        LeaderView v;
        v.pos_ne_m = Vec2(40.0 * step + 100 * k, 30.0 * step * (k % 2 ? 1 : -1) - 500 * k);
        v.ground_velocity_ne_mps = Vec2(80 - k, 5.0 * k - 20);
        v.psi_rad = 0.05 * step - 3 * k;         // unwrapped, far from the course
        v.airspeed_mps = k == 4 ? 2.0 : 80 + k;  // 4: the wind beats it
        const Vec2 wind(3.0 * k - 10, 4.0 - k);
        const double bank = 0.2 + 0.02 * k;
        const Vec2 start(-100.0 * k, 50.0 * k);
        PilotLane& lane = lanes.emplace_back();
        lane.heading_rad = &got[k];
        PilotInputOf(g, start, bank, wind, v, &mem[k], &lane.in);
        want.push_back(LeaderHeadingTarget(g, start, bank, wind, v, &ref[k]));
        ASSERT_EQ(mem[k].leg, ref[k].leg);
      }
      stage.Step(lanes);
      for (int k = 0; k < kLeaders; ++k) {
        ASSERT_TRUE(Same(got[k], want[k]))
            << step << " " << k << ": " << got[k] << " vs " << want[k];
      }
    }
    EXPECT_GT(mem[0].leg, 0);  // the route's legs were flown through
  }
}

// The route's fly-by switch (RouteCourse) leaves a leg exactly where the remaining distance
// falls to the turn's lead R tan(|dchi| / 2) + turn_lead_s Vg, R = Vg^2 / (g tan bank), worked
// out here as the documentation says: its cheap bound first (|v_n| + |v_e| for Vg) must never
// change that, with the ground velocity along the leg or across it, early or late turns.
TEST(Lanes, RouteLeavesALegWhereTheTurnsLeadSays) {
  LeaderGuidance g;
  g.mode = LeaderGuidanceMode::kRoute;
  g.waypoints_ne_m = {Vec2(20000, 0), Vec2(20000, -20000), Vec2(0, -20000)};
  const double bank = 0.26;  // a turn radius of 2.8 km at 85 m/s
  int switched = 0;
  for (double lead_s : {-3.0, 0.0, 4.0}) {
    for (double angle : {0.0, 0.8, 2.3}) {  // the ground velocity's, from the leg
      g.turn_lead_s = lead_s;
      LeaderPilotMemory mem;
      LeaderView v;
      v.ground_velocity_ne_mps = Vec2(85 * std::cos(angle), 85 * std::sin(angle));
      const double gs = v.ground_velocity_ne_mps.norm();
      const double turn = std::abs(WrapPi(math::Atan2(-20000.0, 0.0) - math::Atan2(0.0, 20000.0)));
      const double lead = gs * gs / (kG0 * math::Tan(bank)) * math::Tan(0.5 * turn) + lead_s * gs;
      for (double north = 15000; north < 19000; north += 0.25) {
        v.pos_ne_m = Vec2(north, 0);
        static_cast<void>(RouteCourse(g, Vec2::Zero(), bank, v, &mem));
        const double remaining = (g.waypoints_ne_m[0] - v.pos_ne_m).dot(Vec2(1, 0));
        ASSERT_EQ(mem.leg, remaining > lead ? 0 : 1)
            << "lead " << lead_s << " s, angle " << angle << ", north " << north;
        switched += mem.leg;
      }
    }
  }
  EXPECT_GT(switched, 1000);
}

// RandomStream::Normals on every path draws the bits of one Normal() call after another,
// across batches of every size (odd ones leave a spare for the next batch or call), and
// leaves the stream where those calls leave it.
TEST(Lanes, NormalsInLanesAreNormalCallsBitForBit) {
  for (SimdPath path : SupportedSimdPaths()) {
    SCOPED_TRACE(SimdPathName(path));
    const RandomStream::BoxMuller box_muller = BoxMullerOf(path);
    RandomStream lanes(11, 3, kStreamWind), calls(11, 3, kStreamWind);
    std::vector<double> got;
    long drawn = 0;
    for (int count : {1, 15, 2, 0, 17, 16, 3, 40, 1, 1, 8, 5}) {
      got.assign(count, 0.0);
      lanes.Normals(got.data(), count, box_muller);
      for (int k = 0; k < count; ++k, ++drawn) {
        const double want = calls.Normal();
        ASSERT_TRUE(Same(got[k], want)) << "draw " << drawn << ": " << got[k] << " vs " << want;
      }
      ASSERT_TRUE(Same(lanes.Normal(), calls.Normal())) << "after " << drawn << " draws";
      ++drawn;
    }
    EXPECT_EQ(drawn, 121);
  }
}

// The trace at one instant is the same whichever instants around it are traced: the aircraft
// stage writes back the autopilot output, the command and the rest of the condition only at
// traced steps, so a sample after untraced steps must not read anything they left stale.
TEST(Lanes, TraceSamplesDoNotDependOnTheTraceRate) {
  for (const char* file : {"apf-2d-nofly.yaml", "pid-formation.yaml"}) {
    SCOPED_TRACE(file);
    ScenarioSpec s = LoadScenarioFile(std::string(WINGMAN_SOURCE_DIR) + "/configs/paper/" + file);
    s.duration_s = 30;
    s.disturbances.turbulence_sd_mps = 0.5;
    const PreparedPlant plant = Prepare(s);
    auto trace = [&](int every) {
      std::vector<std::pair<double, std::vector<TraceSample>>> out;
      SimOptions o;
      o.trace_every = every;
      (void)Simulate(s, plant, o, [&](double t, const std::vector<TraceSample>& v) {
        out.push_back({t, v});
      });
      return out;
    };
    const auto every = trace(1), sparse = trace(7);
    ASSERT_GT(sparse.size(), 400u);
    std::size_t k = 0;
    for (const auto& [t, v] : sparse) {
      while (k < every.size() && every[k].first < t) ++k;
      ASSERT_LT(k, every.size());
      ASSERT_EQ(every[k].first, t);
      for (std::size_t i = 0; i < v.size(); ++i) {
        const TraceSample &a = v[i], &b = every[k].second[i];
        const double x[] = {a.phi_rad,
                            a.theta_rad,
                            a.psi_rad,
                            a.speed_mps,
                            a.alpha_rad,
                            a.beta_rad,
                            a.ap.theta_rad,
                            a.ap.phi_rad,
                            a.ap.beta_rad,
                            a.ap.speed_mps,
                            a.actuators.elevator_rad,
                            a.actuators.throttle,
                            a.actuators.aileron_rad,
                            a.actuators.rudder_rad,
                            a.pos_ned_m.x(),
                            a.slot_error_m};
        const double y[] = {b.phi_rad,
                            b.theta_rad,
                            b.psi_rad,
                            b.speed_mps,
                            b.alpha_rad,
                            b.beta_rad,
                            b.ap.theta_rad,
                            b.ap.phi_rad,
                            b.ap.beta_rad,
                            b.ap.speed_mps,
                            b.actuators.elevator_rad,
                            b.actuators.throttle,
                            b.actuators.aileron_rad,
                            b.actuators.rudder_rad,
                            b.pos_ned_m.x(),
                            b.slot_error_m};
        for (std::size_t j = 0; j < std::size(x); ++j) {
          ASSERT_TRUE(Same(x[j], y[j])) << "t=" << t << " aircraft " << i << " field " << j;
        }
      }
    }
  }
}

TEST(Lanes, RunsThatCannotShareTheStagesAreRefused) {
  const ScenarioSpec a =
      LoadScenarioFile(std::string(WINGMAN_SOURCE_DIR) + "/configs/paper/apf-2d-nofly.yaml");
  const PreparedPlant plant = Prepare(a);
  ScenarioSpec b = a;
  b.envelope.bank_rad *= 0.5;  // a constant of the aircraft stage
  ScenarioSpec c = a;
  c.apf.control.lateral.kp *= 2;  // of the APF control stage
  ScenarioSpec d = a;
  d.duration_s += 1;
  EXPECT_TRUE(FlyTogether(a, a, plant));
  EXPECT_FALSE(FlyTogether(a, b, plant));
  EXPECT_FALSE(FlyTogether(a, c, plant));
  EXPECT_FALSE(FlyTogether(a, d, plant));
  std::vector<BatchRun> batch(2);
  batch[0].spec = &a;
  batch[1].spec = &b;
  EXPECT_THROW(SimulateBatch(batch, plant), std::invalid_argument);
}

}  // namespace
}  // namespace wingman
