// The CommandSource contract: entries in time order, nullopt ends the stream, and an entry
// with nothing in it is a no-op that makes the simulator ask again at its time (what
// `wingman live` relies on to hand a command over at the step it arrives).

#include <gtest/gtest.h>

#include <cstring>

#include "wingman/config.h"
#include "wingman/sim.h"

namespace wingman {
namespace {

ScenarioSpec Spec() { return ParseScenario("duration_s: 20\nfollowers: 2\n", "source.yaml"); }

bool SameBits(double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0; }

void ExpectSameRun(const RunResult& a, const RunResult& b) {
  EXPECT_EQ(a.steps, b.steps);
  EXPECT_TRUE(SameBits(a.metrics.min_separation.min_m, b.metrics.min_separation.min_m));
  EXPECT_TRUE(SameBits(a.metrics.rms_formation_error_m, b.metrics.rms_formation_error_m));
  EXPECT_TRUE(SameBits(a.metrics.peak_bank_rad, b.metrics.peak_bank_rad));
  EXPECT_TRUE(SameBits(a.metrics.peak_bank_time_s, b.metrics.peak_bank_time_s));
  EXPECT_TRUE(SameBits(a.metrics.peak_load_factor, b.metrics.peak_load_factor));
  ASSERT_EQ(a.metrics.pairs.size(), b.metrics.pairs.size());
  for (std::size_t i = 0; i < a.metrics.pairs.size(); ++i) {
    EXPECT_TRUE(SameBits(a.metrics.pairs[i].min_m, b.metrics.pairs[i].min_m)) << i;
  }
}

TEST(CommandSource, EmptyEntriesAskAgainAndChangeNothing) {
  const ScenarioSpec s = Spec();
  const PreparedPlant plant = Prepare(s);
  const long k = 730;  // the step the command arrives at
  const ScheduleEntry turn =
      ParseCommand(s, "time_s: 7.3, heading_deg: 60, turn: right", "test", 1);

  // The command given up front, as `sim --commands` would read it.
  bool given = false;
  const RunResult upfront = Simulate(s, plant, {}, {}, [&]() -> std::optional<ScheduleEntry> {
    if (given) return std::nullopt;
    given = true;
    return turn;
  });

  // A live-style source: "nothing yet" every step, then the command stamped with its step.
  long polls = 0, next = 0;  // `next`: the step at which the simulator asks next
  bool sent = false;
  const RunResult live = Simulate(s, plant, {}, {}, [&]() -> std::optional<ScheduleEntry> {
    ++polls;
    if (next == k && !sent) {
      sent = true;  // applied at once; the simulator asks again within the same step
      ScheduleEntry e = turn;
      e.time_s = static_cast<double>(k) * s.dt_s;
      return e;
    }
    ScheduleEntry later;
    later.time_s = static_cast<double>(++next) * s.dt_s;
    return later;
  });
  ExpectSameRun(upfront, live);
  // Asked at every step (once more at the command's step).
  EXPECT_EQ(polls, upfront.steps + 2);

  // And the command did something: without it the run differs.
  const RunResult none = Simulate(s, plant);
  EXPECT_FALSE(SameBits(none.metrics.peak_bank_rad, upfront.metrics.peak_bank_rad));
  // Empty entries alone change nothing at all.
  long n = 0;
  const RunResult idle = Simulate(s, plant, {}, {}, [&]() -> std::optional<ScheduleEntry> {
    ScheduleEntry later;
    later.time_s = static_cast<double>(++n) * s.dt_s;
    return later;
  });
  ExpectSameRun(none, idle);
}

// A command reads the aircraft's state at its step, as the same entry scheduled in the
// scenario does (the aircraft stage writes the state back only at steps where something will
// read it): here the leader is mid-turn, so that the turn it orders depends on its heading.
TEST(CommandSource, ACommandReadsTheStateAtItsStepAsAScheduledEntryDoes) {
  ScenarioSpec s = Spec();
  s.schedule.push_back(ParseCommand(s, "time_s: 1, heading_deg: 90, turn: right", "test", 1));
  s.schedule.push_back(ParseCommand(s, "time_s: 2, follower_mode: autonomous", "test", 2));
  const PreparedPlant plant = Prepare(s);
  for (const char* line :
       {"time_s: 7.3, heading_deg: 30, turn: right", "time_s: 7.3, follower_mode: formation"}) {
    SCOPED_TRACE(line);
    const ScheduleEntry e = ParseCommand(s, line, "test", 3);
    bool given = false;
    const RunResult commanded = Simulate(s, plant, {}, {}, [&]() -> std::optional<ScheduleEntry> {
      if (given) return std::nullopt;
      given = true;
      return e;
    });
    ScenarioSpec scheduled = s;
    scheduled.schedule.push_back(e);
    ExpectSameRun(Simulate(scheduled, plant), commanded);
    // And the command did something.
    const RunResult plain = Simulate(s, plant);
    const Metrics& a = plain.metrics;
    const Metrics& b = commanded.metrics;
    EXPECT_FALSE(SameBits(a.min_separation.min_m, b.min_separation.min_m) &&
                 SameBits(a.peak_bank_time_s, b.peak_bank_time_s) &&
                 SameBits(a.peak_load_factor, b.peak_load_factor));
  }
}

TEST(CommandSource, AnObstacleDroppedAtTheStartIsAnObstacleOfTheWorld) {
  const std::string base =
      "duration_s: 30\nfollowers: 2\nformation_law: apf\napf: {dimensions: 2}\n"
      "leader: {north_m: 0, east_m: 0, altitude_m: 3048, heading_deg: 0}\n";
  const ScenarioSpec with_world =
      ParseScenario(base +
                        "world:\n  obstacles:\n    - {north_m: 900, east_m: 60, altitude_m: 3048, "
                        "radius_m: 20, repulsive_radius_m: 60}\n",
                    "world.yaml");
  const ScenarioSpec bare = ParseScenario(base, "bare.yaml");
  const std::string drop =
      "obstacle: {north_m: 900, east_m: 60, altitude_m: 3048, radius_m: 20, "
      "repulsive_radius_m: 60}";
  auto dropped_at = [&](double t) {
    bool given = false;
    const ScheduleEntry e =
        ParseCommand(bare, "time_s: " + std::to_string(t) + ", " + drop, "test", 1);
    EXPECT_TRUE(e.obstacle.has_value());
    return Simulate(bare, Prepare(bare), {}, {}, [&]() -> std::optional<ScheduleEntry> {
      if (given) return std::nullopt;
      given = true;
      return e;
    });
  };
  const RunResult world = Simulate(with_world, Prepare(with_world));
  const RunResult at_start = dropped_at(0.0);
  ExpectSameRun(world, at_start);
  ASSERT_EQ(at_start.metrics.obstacle_clearance.size(), 1u);
  EXPECT_TRUE(SameBits(world.metrics.obstacle_clearance[0].min_m,
                       at_start.metrics.obstacle_clearance[0].min_m));
  // Dropped later: its clearance is measured from then on, and the flight differs.
  const RunResult later = dropped_at(5.0);
  ASSERT_EQ(later.metrics.obstacle_clearance.size(), 1u);
  EXPECT_GE(later.metrics.obstacle_clearance[0].time_s, 5.0);
  const RunResult none = Simulate(bare, Prepare(bare));
  EXPECT_TRUE(none.metrics.obstacle_clearance.empty());
  EXPECT_FALSE(SameBits(none.metrics.rms_formation_error_m, later.metrics.rms_formation_error_m));
  // A bad obstacle names its key.
  try {
    (void)ParseCommand(bare, "time_s: 1, obstacle: {north_m: 1, east_m: 2, altitude_m: 3}", "cmds",
                       4);
    ADD_FAILURE() << "no error";
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.key(), "obstacle.radius_m");
    EXPECT_EQ(e.line(), 4);
  }
}

TEST(CommandSource, NulloptEndsTheStream) {
  const ScenarioSpec s = Spec();
  long polls = 0;
  const RunResult r = Simulate(s, Prepare(s), {}, {}, [&]() -> std::optional<ScheduleEntry> {
    ++polls;
    return std::nullopt;
  });
  EXPECT_EQ(r.status, RunStatus::kOk);
  EXPECT_EQ(polls, 1);
}

}  // namespace
}  // namespace wingman
