#include "wingman/config.h"

#include <gtest/gtest.h>
#include <yaml-cpp/yaml.h>

#include <bit>
#include <cstdint>
#include <string>

#include "wingman/detail/yaml_reader.h"

namespace wingman {
namespace {

const char* kMinimal = R"(duration_s: 30
followers: 2
)";

// Expects ParseScenario to reject `yaml` naming `key` on `line` with `fragment` in the message.
void ExpectRejected(const std::string& yaml, const std::string& key, int line,
                    const std::string& fragment) {
  try {
    (void)ParseScenario(yaml, "case.yaml");
    ADD_FAILURE() << "accepted:\n" << yaml;
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.file(), "case.yaml");
    EXPECT_EQ(e.key(), key) << e.what();
    if (line > 0) {
      EXPECT_EQ(e.line(), line) << e.what();
    }
    EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("case.yaml:"), std::string::npos) << e.what();
  }
}

// The reader's own number parsing (std::from_chars for plain decimals) against yaml-cpp's:
// every text either reads as the same bits or is rejected by both.
TEST(Config, NumbersReadAsYamlCppReadsThem) {
  for (const char* text : {"0",
                           "-0",
                           "7",
                           "017",
                           "0x1F",
                           "+5",
                           "1.",
                           ".5",
                           "-.5",
                           "1e5",
                           "1E+5",
                           "2.5e-05",
                           "78.123456789012345",
                           "3.14159265358979323846264338",
                           "1e-320",
                           "1e999",
                           "12345678901",
                           "-9223372036854775808",
                           "9223372036854775808",
                           "0.1",
                           "5 ",
                           " 5",
                           "1,5",
                           "inf",
                           ".inf",
                           "nan",
                           "1_000",
                           "0.30000000000000004",
                           "1e-400",
                           "-1e-400",
                           "2.4703282292062327e-324",
                           "4.9406564584124654e-324",
                           "4503599627370497.5"}) {
    SCOPED_TRACE(text);
    const YAML::Node root = YAML::Load(std::string("{x: '") + text + "'}");
    detail::Map m("t.yaml", root, "");
    bool want_ok = true;
    double want = 0;
    try {
      want = root["x"].as<double>();
    } catch (const YAML::Exception&) {
      want_ok = false;
    }
    want_ok = want_ok && std::isfinite(want);
    try {
      const double got = *m.OptNumber("x", detail::kAny);
      ASSERT_TRUE(want_ok) << got;
      EXPECT_EQ(std::bit_cast<std::uint64_t>(got), std::bit_cast<std::uint64_t>(want));
    } catch (const ConfigError&) {
      EXPECT_FALSE(want_ok) << want;
    }
    bool int_ok = true;
    long long want_int = 0;
    try {
      want_int = root["x"].as<long long>();
    } catch (const YAML::Exception&) {
      int_ok = false;
    }
    int_ok = int_ok && want_int >= -1000000 && want_int <= 1000000;
    try {
      EXPECT_EQ(m.Int("x", 0, -1000000, 1000000), want_int);
      EXPECT_TRUE(int_ok);
    } catch (const ConfigError&) {
      EXPECT_FALSE(int_ok) << want_int;
    }
  }
}

TEST(Config, MinimalScenarioGetsDefaults) {
  const ScenarioSpec s = ParseScenario(kMinimal, "m.yaml");
  EXPECT_EQ(s.followers, 2);
  EXPECT_DOUBLE_EQ(s.dt_s, 0.01);
  EXPECT_EQ(s.initial_shape.name, "wall");
  ASSERT_EQ(s.follower_init.size(), 2u);
  // Followers start in their wall slots beside the leader at the trim altitude.
  EXPECT_NEAR(s.follower_init[0].pos_ned_m.y(), 50.0, 1e-12);
  EXPECT_NEAR(s.leader.pos_ned_m.z(), -3048.0, 1e-9);
}

TEST(Config, PaperScenarioParses) {
  const ScenarioSpec s =
      LoadScenarioFile(std::string(WINGMAN_SOURCE_DIR) + "/configs/paper/pid-formation.yaml");
  ASSERT_EQ(s.schedule.size(), 2u);
  ASSERT_TRUE(s.schedule[0].manoeuvre.has_value());
  EXPECT_EQ(s.schedule[0].manoeuvre->mode, FlightMode::kHeadingVariableAltitude);
  EXPECT_EQ(s.schedule[0].manoeuvre->turn, TurnDirection::kRight);
  EXPECT_DOUBLE_EQ(s.schedule[0].manoeuvre->heading_rad, Deg(180));
  EXPECT_EQ(s.schedule[0].shape->name, "line_astern");
  EXPECT_EQ(s.schedule[1].shape->name, "echelon_right");
}

TEST(Config, UnknownKeysAreErrors) {
  ExpectRejected("duration_s: 30\nfolowers: 3\n", "folowers", 2, "unknown key");
  ExpectRejected("duration_s: 30\nautopilot:\n  heading: {kp: 1, kq: 2}\n", "autopilot.heading.kq",
                 3, "unknown key");
}

TEST(Config, WrongTypesAreErrors) {
  ExpectRejected("duration_s: thirty\n", "duration_s", 1, "expected a number");
  ExpectRejected("duration_s: 30\nfollowers: 2.5\n", "followers", 2, "expected an integer");
  ExpectRejected("duration_s: 30\nleader: [1, 2]\n", "leader", 2, "expected a mapping");
  ExpectRejected("duration_s: 30\nschedule: {time_s: 1}\n", "schedule", 2, "expected a list");
}

TEST(Config, MissingRequiredValuesAreErrors) {
  ExpectRejected("followers: 2\n", "duration_s", 1, "missing");
  ExpectRejected("duration_s: 30\nschedule:\n  - {shape: vic}\n", "schedule[0].time_s", 3,
                 "missing");
  ExpectRejected("duration_s: 30\nschedule:\n  - {time_s: 5, mode: heading_constant_altitude}\n",
                 "schedule[0].heading_deg", 3, "needs it");
}

TEST(Config, OutOfRangeValuesAreErrors) {
  ExpectRejected("duration_s: 30\nfollowers: 0\n", "followers", 2, "[1, 64]");
  ExpectRejected("duration_s: 30\nspacing_m: -5\n", "spacing_m", 2,
                 "expected a number in (0, 100000]");
  ExpectRejected("duration_s: 30\ndt_s: 0.5\n", "dt_s", 2, "[0.0001, 0.1]");
  ExpectRejected("duration_s: 1e6\ndt_s: 0.001\n", "duration_s", 1, "between 1 and 1e8 time steps");
  ExpectRejected("duration_s: 1.005\ndt_s: 0.01\n", "duration_s", 1, "whole number of dt_s");
  ExpectRejected("duration_s: 30\nairframe:\n  limits: {throttle: [0.9, 1.0]}\n",
                 "airframe.limits.throttle", 3, "containing the trim throttle 0.6");
  ExpectRejected("duration_s: 30\nspacing_m: 40\nspacing_m: 50\n", "spacing_m", 3, "duplicate key");
  ExpectRejected("duration_s: 30\nschedule:\n  - {time_s: 45, shape: vic}\n", "schedule[0].time_s",
                 3, "[0, 30]");
  ExpectRejected("duration_s: 30\nschedule:\n  - {time_s: 5, vertical_speed_mps: 9}\n",
                 "schedule[0].vertical_speed_mps", 3, "[-5.08, 5.08]");
  ExpectRejected("duration_s: 30\nairframe:\n  geometry: {mass_kg: 0}\n",
                 "airframe.geometry.mass_kg", 3, "positive");
  ExpectRejected("duration_s: 30\nairframe:\n  limits: {elevator_deg: [5, -5]}\n",
                 "airframe.limits.elevator_deg", 3, "min < max");
  ExpectRejected("duration_s: .nan\n", "duration_s", 1, "expected a number");
}

TEST(Config, InconsistentValuesAreErrors) {
  ExpectRejected("duration_s: 30\nfollowers: 2\nfollower_initial: [{north_m: 0}]\n",
                 "follower_initial", 3, "list of 2");
  ExpectRejected(
      "duration_s: 30\nfollowers: 2\nschedule:\n  - {time_s: 1, shape: {name: custom, slots: "
      "[[1, 2, 3]]}}\n",
      "schedule[0].shape.slots", 4, "list of 2 slots");
  ExpectRejected("duration_s: 30\nschedule:\n  - {time_s: 1, heading_deg: 90, speed_mps: 90}\n",
                 "schedule[0].mode", 3, "several flight modes");
  ExpectRejected(
      "duration_s: 30\nschedule:\n  - {time_s: 1, mode: hold_altitude, heading_deg: 90}\n",
      "schedule[0].heading_deg", 3, "not used by mode hold_altitude");
  ExpectRejected("duration_s: 30\nschedule:\n  - {time_s: 1, mode: loop}\n", "schedule[0].mode", 3,
                 "expected one of reach_altitude");
  ExpectRejected("duration_s: 30\nschedule:\n  - {time_s: 1, shape: pretzel}\n",
                 "schedule[0].shape", 3, "expected a shape");
  ExpectRejected("duration_s: 30\nairframe:\n  matrices: {}\n  derivatives: {cl_alpha: 5}\n",
                 "airframe.matrices", 3, "one or the other");
}

TEST(Config, ApfAndWorldErrors) {
  const std::string apf = "duration_s: 30\nformation_law: apf\n";
  // A time step longer than the APF period.
  ExpectRejected("duration_s: 30\ndt_s: 0.1\nformation_law: apf\napf: {rate_hz: 20}\n",
                 "apf.rate_hz", 4, "between dt_s");
  // Checked without an apf section too.
  ExpectRejected("duration_s: 30\ndt_s: 0.03\nformation_law: apf\n", "apf.rate_hz", 1,
                 "whole number of dt_s steps");
  ExpectRejected(apf + "apf: {rate_hz: 3}\n", "apf.rate_hz", 3, "whole number of dt_s steps");
  ExpectRejected(apf + "apf: {dimensions: 4}\n", "apf.dimensions", 3, "[2, 3]");
  ExpectRejected(apf + "apf: {solver: magic}\n", "apf.solver", 3, "stencil, full_grid, analytic");
  ExpectRejected(apf + "apf: {leader: {k_r1: -1}}\n", "apf.leader.k_r1", 3, "positive");
  ExpectRejected(apf + "apf: {grid: {spacing_m: 0.001}}\n", "apf.grid.spacing_m", 3,
                 "at most 1e+09 grid points");
  ExpectRejected(apf + "apf: {solver: full_grid, grid: {spacing_m: 0.1}}\n", "apf.grid.spacing_m",
                 3, "for full_grid");
  ExpectRejected(apf + "apf: {grid: {spacing_m: 500}}\n", "apf.grid.spacing_m", 3,
                 "at least 3 grid points per axis");
  ExpectRejected(apf + "spacing_m: 60\nschedule:\n  - {time_s: 5, shape: line_astern}\n",
                 "schedule[0].shape", 5, "slot of F4 [-240, 0, 0] m lies outside the APF grid");
  ExpectRejected(apf + "apf: {radius: {speed_low_mps: 200}}\n", "apf.radius.speed_low_mps", 3,
                 "below speed_high_mps");
  ExpectRejected(apf +
                     "world:\n  obstacles:\n    - {north_m: 0, east_m: 0, altitude_m: 3000, "
                     "radius_m: 30, tolerance_m: 0}\n",
                 "world.obstacles[0].tolerance_m", 5, "positive");
  ExpectRejected(apf +
                     "world:\n  obstacles:\n    - {north_m: 0, east_m: 0, altitude_m: 3000, "
                     "radius_m: 30, repulsive_radius_m: 20}\n",
                 "world.obstacles[0].repulsive_radius_m", 5, "larger than radius_m");
  ExpectRejected(apf + "world:\n  obstacles:\n    - {north_m: 0, altitude_m: 3000, radius_m: 30}\n",
                 "world.obstacles[0].east_m", 5, "missing");
  ExpectRejected(apf + "world:\n  no_fly_zones:\n    - {north_m: 0, east_m: 0, radius_m: -1}\n",
                 "world.no_fly_zones[0].radius_m", 5, "positive");
  ExpectRejected(apf + "world: {sensing_range_m: 0}\n", "world.sensing_range_m", 3, "positive");
  ExpectRejected("duration_s: 30\nformation_law: potential\n", "formation_law", 2,
                 "expected one of pid, apf");
}

TEST(Config, PaperApfScenariosParse) {
  const ScenarioSpec two =
      LoadScenarioFile(std::string(WINGMAN_SOURCE_DIR) + "/configs/paper/apf-2d-nofly.yaml");
  EXPECT_EQ(two.law, FormationLaw::kApf);
  EXPECT_TRUE(two.apf.planar);
  ASSERT_EQ(two.world.no_fly_zones.size(), 1u);
  EXPECT_DOUBLE_EQ(two.world.no_fly_zones[0].repulsive_radius_m, 2800.0);
  const ScenarioSpec three = LoadScenarioFile(std::string(WINGMAN_SOURCE_DIR) +
                                              "/configs/paper/apf-3d-moving-obstacle.yaml");
  EXPECT_FALSE(three.apf.planar);
  EXPECT_DOUBLE_EQ(three.apf.grid.spacing_m, 4.0);
  ASSERT_EQ(three.world.obstacles.size(), 1u);
  EXPECT_DOUBLE_EQ(three.world.obstacles[0].velocity_ned_mps.x(), 92.3111);
  EXPECT_EQ(three.schedule[2].shape->slots[0], Vec3(-30, 0, -20));
}

TEST(Config, NotYamlIsAnError) { ExpectRejected("duration_s: [30\n", "", 0, "not valid YAML"); }

TEST(Config, InferredModes) {
  const ScenarioSpec s = ParseScenario(
      "duration_s: 30\nschedule:\n"
      "  - {time_s: 1, heading_deg: 90}\n"
      "  - {time_s: 2, heading_deg: 90, vertical_speed_mps: 1}\n"
      "  - {time_s: 3, altitude_m: 3100}\n"
      "  - {time_s: 4, speed_mps: 90, vertical_speed_mps: -1}\n"
      "  - {time_s: 5, sideslip_deg: 2}\n",
      "i.yaml");
  const FlightMode want[] = {FlightMode::kHeadingConstantAltitude,
                             FlightMode::kHeadingVariableAltitude, FlightMode::kReachAltitude,
                             FlightMode::kSpeedVariableAltitude,
                             FlightMode::kSideslipConstantAltitude};
  ASSERT_EQ(s.schedule.size(), 5u);
  for (int i = 0; i < 5; ++i) EXPECT_EQ(s.schedule[i].manoeuvre->mode, want[i]) << i;
}

TEST(Config, UserMatricesReplaceTheDefaultModel) {
  const ScenarioSpec def = ParseScenario(kMinimal, "d.yaml");
  std::string yaml = "duration_s: 10\nairframe:\n  matrices:\n";
  auto rows = [&](const char* name, const Eigen::MatrixXd& m) {
    yaml += std::string("    ") + name + ": [";
    for (int i = 0; i < m.rows(); ++i) {
      yaml += i ? ", [" : "[";
      for (int j = 0; j < m.cols(); ++j) yaml += (j ? ", " : "") + std::to_string(m(i, j) * 1.1);
      yaml += "]";
    }
    yaml += "]\n";
  };
  rows("a_lon", def.airframe.a_lon);
  rows("b_lon", def.airframe.b_lon);
  rows("a_lat", def.airframe.a_lat);
  rows("b_lat", def.airframe.b_lat);
  const ScenarioSpec s = ParseScenario(yaml, "u.yaml");
  EXPECT_NEAR(s.airframe.a_lon(2, 2), 1.1 * def.airframe.a_lon(2, 2), 1e-5);
  EXPECT_NE(s.airframe.source.find("u.yaml"), std::string::npos);
  ExpectRejected("duration_s: 10\nairframe:\n  matrices:\n    a_lon: [[1, 2], [3, 4]]\n",
                 "airframe.matrices.a_lon", 4, "4x4 matrix");
}

TEST(Config, CommandLinesParseWithTheirOwnLocation) {
  const ScenarioSpec s = ParseScenario(kMinimal, "m.yaml");
  const ScheduleEntry e = ParseCommand(s, "time_s: 4, heading_deg: 45, shape: vic", "stdin", 7);
  EXPECT_EQ(e.origin, "stdin:7");
  EXPECT_EQ(e.manoeuvre->mode, FlightMode::kHeadingConstantAltitude);
  EXPECT_EQ(e.shape->name, "vic");
  try {
    (void)ParseCommand(s, "{time_s: 4, shpe: vic}", "stdin", 9);
    ADD_FAILURE();
  } catch (const ConfigError& ce) {
    EXPECT_EQ(ce.line(), 9);
    EXPECT_EQ(ce.key(), "shpe");
  }
}

// A leader on a route takes no heading: not from the schedule (refused at load) and not from
// a run-time command (`--commands`, `wingman live`), which is refused at its line.
TEST(Config, HeadingCommandsForALeaderOnARouteAreRefused) {
  const ScenarioSpec s =
      LoadScenarioFile(std::string(WINGMAN_SOURCE_DIR) + "/configs/paper/apf-2d-nofly-route.yaml");
  ASSERT_EQ(s.leader_guidance.mode, LeaderGuidanceMode::kRoute);
  EXPECT_EQ(ParseCommand(s, "time_s: 30, shape: box", "stdin", 3).shape->name, "box");
  try {
    (void)ParseCommand(s, "time_s: 30, heading_deg: 90", "stdin", 4);
    ADD_FAILURE() << "a heading command on a route was accepted";
  } catch (const ConfigError& ce) {
    EXPECT_EQ(ce.line(), 4);
    EXPECT_EQ(ce.key(), "heading_deg");
    EXPECT_NE(ce.message().find("flies a route"), std::string::npos) << ce.message();
  }
}

}  // namespace
}  // namespace wingman
