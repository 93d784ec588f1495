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
