// Exposure: the flight time during which each circumstance and phase held, accumulated by the
// simulator (checked on runs whose exposure is known), the rate ratio against it and its exact
// interval (on a published case and on constructed records), and the exposure table's round
// trip through the store, the export and the replay.

#include <gtest/gtest.h>
#include <sqlite3.h>

#include <cmath>
#include <limits>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "campaign_runs.h"
#include "wingman/config.h"
#include "wingman/mc/stats.h"
#include "wingman/sim.h"

namespace wingman {
namespace {

double Held(const Exposure& e, Exposed k) { return e.held_s[static_cast<int>(k)]; }

const Exposure& Unit(const RunResult& r, int a, int b = -1) {
  for (const Exposure& e : r.metrics.exposure) {
    if (e.a == a && e.b == b) return e;
  }
  ADD_FAILURE() << "no exposure of " << a << ", " << b;
  static const Exposure none;
  return none;
}

// Every unit: the flight time, and exactly one phase at a time.
void ExpectWholeFlight(const RunResult& r) {
  const int n = static_cast<int>(r.metrics.saturation_fraction_per_aircraft.size());
  ASSERT_EQ(static_cast<int>(r.metrics.exposure.size()), n + n * (n - 1) / 2);
  for (const Exposure& e : r.metrics.exposure) {
    EXPECT_NEAR(e.flown_s, r.end_time_s, 1e-9) << e.a << "-" << e.b;
    double phases = 0;
    for (int k = 0; k < kExposedCount; ++k) {
      EXPECT_GE(e.held_s[k], 0.0);
      EXPECT_LE(e.held_s[k], e.flown_s + 1e-9);
      if (IsPhase(static_cast<Exposed>(k))) phases += e.held_s[k];
    }
    EXPECT_NEAR(phases, e.flown_s, 1e-9) << e.a << "-" << e.b;
  }
}

// GIVEN a PID follower on a link that loses every message (the first one included)
// WHEN it flies 60 s
// THEN its link was dropped all 60 s and stale from the second tick on (59 s): at t = 0 its
// data (the start's) is not yet a tick old; the leader has neither; the pair has the follower's.
TEST(Exposure, ALinkThatLosesEveryMessageIsDroppedAllFlightAndStaleAfterOneTick) {
  const ScenarioSpec s = ParseScenario(
      "duration_s: 60\nfollowers: 1\ndisturbances: {dropout_probability: 1}\n", "drop.yaml");
  const RunResult r = Simulate(s, Prepare(s));
  ASSERT_EQ(r.status, RunStatus::kOk) << r.message;
  ExpectWholeFlight(r);
  const Exposure& f1 = Unit(r, 1);
  EXPECT_EQ(Held(f1, Exposed::kLinkDropped), 60.0);
  EXPECT_NEAR(Held(f1, Exposed::kLinkStale), 59.0, 1e-9);
  const Exposure& leader = Unit(r, 0);
  EXPECT_EQ(Held(leader, Exposed::kLinkDropped), 0.0);
  EXPECT_EQ(Held(leader, Exposed::kLinkStale), 0.0);
  const Exposure& pair = Unit(r, 0, 1);
  EXPECT_EQ(Held(pair, Exposed::kLinkDropped), 60.0);
  EXPECT_NEAR(Held(pair, Exposed::kLinkStale), 59.0, 1e-9);
}

// GIVEN an APF link with 3 s of latency (three 1 Hz ticks), or none
// THEN with latency every tick's data is old from the second tick on (the first tick has only
// the present); without it, never: a tick's data is fresh until the next.
TEST(Exposure, LatencyMakesTheLinkStaleFromTheSecondTickAndNoLatencyNever) {
  for (const double latency_s : {0.0, 3.0}) {
    const ScenarioSpec s = ParseScenario(
        "duration_s: 20\nfollowers: 2\nformation_law: apf\n"
        "apf: {dimensions: 2, grid: {half_extent_m: 200, spacing_m: 2}}\n"
        "disturbances: {latency_s: " +
            std::to_string(latency_s) + "}\n",
        "latency.yaml");
    const RunResult r = Simulate(s, Prepare(s));
    ASSERT_EQ(r.status, RunStatus::kOk) << r.message;
    ExpectWholeFlight(r);
    for (int f : {1, 2}) {
      EXPECT_NEAR(Held(Unit(r, f), Exposed::kLinkStale), latency_s > 0 ? 19.0 : 0.0, 1e-9)
          << latency_s;
      EXPECT_EQ(Held(Unit(r, f), Exposed::kLinkDropped), 0.0);
    }
    EXPECT_NEAR(Held(Unit(r, 1, 2), Exposed::kLinkStale), latency_s > 0 ? 19.0 : 0.0, 1e-9);
  }
}

// GIVEN the leader flying straight through a zone (600 m of chord) and a turn of 60 deg
// THEN its time inside and its time turning are what the trace shows at the samples (every
// 1 s), and within a sample of the continuous times (the clearance's inside_s, the trace at
// every step); the follower, 400 m off, has the leader's inside and turning too (they are the
// flight's), and never its own slot inside.
TEST(Exposure, TheLeadersTimeInsideAndTurningAreTheTracesAtTheSamples) {
  const ScenarioSpec s = ParseScenario(
      "duration_s: 60\nfollowers: 1\n"
      "initial_shape: {name: custom, slots: [[0, 400, 0]]}\n"
      "world:\n  no_fly_zones: [{name: ahead, north_m: 2500, east_m: 0, radius_m: 300}]\n"
      "schedule:\n  - {time_s: 40, heading_deg: 60}\n",
      "inside.yaml");
  SimOptions o;
  o.trace_every = 1;
  double inside_samples = 0, turning_samples = 0, turning_steps = 0;
  long step = 0;
  const double dt = s.dt_s;
  const long every = std::lround(1.0 / (s.apf.rate_hz * dt));
  const RunResult r = Simulate(s, Prepare(s), o, [&](double, const std::vector<TraceSample>& x) {
    const TraceSample& l = x[0];
    const bool inside = std::hypot(l.pos_ned_m.x() - 2500.0, l.pos_ned_m.y()) < 300.0;
    const bool turning =
        std::abs(l.targets.heading_rad - l.psi_rad) > Deg(2) || std::abs(l.phi_rad) > Deg(5);
    const bool flown = step < std::lround(s.duration_s / dt);  // the last instant flies nothing
    if (flown && step % every == 0) {
      inside_samples += inside;
      turning_samples += turning;
    }
    if (flown) turning_steps += turning;
    ++step;
  });
  ASSERT_EQ(r.status, RunStatus::kOk) << r.message;
  ExpectWholeFlight(r);
  const Exposure& leader = Unit(r, 0);
  const double period = every * dt;
  EXPECT_NEAR(Held(leader, Exposed::kLeaderInside), inside_samples * period, 1e-9);
  EXPECT_NEAR(Held(leader, Exposed::kLeaderInside), r.metrics.clearances[0].inside_s, period);
  EXPECT_GT(Held(leader, Exposed::kLeaderInside), 6.0);
  EXPECT_NEAR(Held(leader, Exposed::kLeaderTurning), turning_samples * period, 1e-9);
  EXPECT_NEAR(Held(leader, Exposed::kLeaderTurning), turning_steps * dt, period);
  EXPECT_GT(Held(leader, Exposed::kLeaderTurning), 3.0);
  const Exposure& f1 = Unit(r, 1);
  EXPECT_EQ(Held(f1, Exposed::kLeaderInside), Held(leader, Exposed::kLeaderInside));
  EXPECT_EQ(Held(f1, Exposed::kLeaderTurning), Held(leader, Exposed::kLeaderTurning));
  EXPECT_EQ(Held(f1, Exposed::kSlotInside), 0.0);
  // The phases: join-up until the slot is held (reached at 0 here: the follower starts in it),
  // then leader_turn exactly while turning, else steady.
  EXPECT_EQ(Held(f1, Exposed::kLeaderTurn), Held(leader, Exposed::kLeaderTurning));
}

}  // namespace

namespace mc {
namespace {

// Fay's example of R's rateratio.test (its vignette, "Testing the Ratio of Two Poisson
// Rates"): 2 events in 17877 of exposure against 9 in 16660: ratio 0.2070941557, exact 95 %
// interval [0.02177406, 1.00054910].
TEST(Exposure, TheRateRatioAndItsIntervalAreTheConditionalBinomialsExactOnes) {
  const RateRatio r = ExposureRateRatio(2, 11, 17877, 17877 + 16660);
  EXPECT_NEAR(r.value, 0.2070941557, 1e-9);
  EXPECT_NEAR(r.lower95, 0.02177406, 1e-7);
  EXPECT_NEAR(r.upper95, 1.00054910, 1e-7);
  // Every event with it: no upper bound; none with it: 0, and a finite upper bound.
  EXPECT_TRUE(std::isinf(ExposureRateRatio(3, 3, 10, 100).value));
  EXPECT_TRUE(std::isinf(ExposureRateRatio(3, 3, 10, 100).upper95));
  EXPECT_GT(ExposureRateRatio(3, 3, 10, 100).lower95, 1.0);
  EXPECT_EQ(ExposureRateRatio(0, 3, 10, 100).value, 0.0);
  EXPECT_EQ(ExposureRateRatio(0, 3, 10, 100).lower95, 0.0);
  EXPECT_TRUE(std::isfinite(ExposureRateRatio(0, 3, 10, 100).upper95));
  // Undefined: no event; held always (nothing to compare with); held never.
  EXPECT_TRUE(std::isnan(ExposureRateRatio(0, 0, 10, 100).value));
  EXPECT_TRUE(std::isnan(ExposureRateRatio(3, 3, 100, 100).value));
  EXPECT_TRUE(std::isnan(ExposureRateRatio(0, 3, 0, 100).value));
}

RunRecord Constructed(long id, int nfz_with_drop, int nfz_without, bool collision_with_drop) {
  RunRecord r;
  r.run_id = id;
  r.status = "ok";
  r.metrics.fill(0.0);
  auto event = [&](const char* kind, int a, int b, bool dropped) {
    EventRow e;
    e.kind = kind;
    e.a = a;
    e.b = b;
    e.phase = "steady";
    e.link_dropped = dropped;
    e.link_stale = true;
    r.events.push_back(e);
  };
  for (int i = 0; i < nfz_with_drop; ++i) event("nfz_entry", 1, -1, true);
  for (int i = 0; i < nfz_without; ++i) event("nfz_entry", 2, -1, false);
  event("nfz_entry", 0, -1, false);  // the leader's own: apart from the followers'
  if (collision_with_drop) event("collision", 1, 2, true);
  auto unit = [&](int a, int b, double dropped_s) {
    ExposureRow u;
    u.a = a;
    u.b = b;
    u.who = WhoLabel(a, b);
    u.flown_s = 100;
    u.link_dropped_s = dropped_s;
    u.link_stale_s = 100;  // held all the time: nothing to compare with
    u.steady_s = 100;
    r.exposure.push_back(u);
  };
  unit(0, -1, 90);  // the leader's time counts for no follower class
  unit(1, -1, 10);
  unit(2, -1, 10);
  unit(0, 1, 10);
  unit(0, 2, 10);
  unit(1, 2, 20);
  return r;
}

// GIVEN 10 runs whose followers' links drop 10 % of the time, and whose followers' incursions
// had a dropped link 3 times in 4
// THEN along link_dropped: 75 % of the events against 10 % of the follower-seconds, a ratio of
// (15 / 200) / (5 / 1800) = 27 whose interval is above 1: a driver; link_stale held all the
// time and had every event: no ratio (nothing without it); the leader's own incursion and time
// stay out; the collision counts against pair-seconds.
TEST(Exposure, ADriverStandsOutOfItsExposureAndTheBackgroundDoesNot) {
  std::vector<RunRecord> rows;
  for (long i = 0; i < 10; ++i)
    rows.push_back(Constructed(i, i < 5 ? 3 : 0, i < 5 ? 1 : 0, i == 0));
  const CampaignStats s = ComputeStats(rows);
  const ClassExposure* nfz = nullptr;
  const ClassExposure* collision = nullptr;
  for (const ClassExposure& x : s.exposure) {
    if (x.name == "nfz_incursion") nfz = &x;
    if (x.name == "collision") collision = &x;
  }
  ASSERT_NE(nfz, nullptr);
  EXPECT_EQ(nfz->unit, "follower_s");
  EXPECT_EQ(nfz->events, 20);
  EXPECT_EQ(nfz->exposure_s, 2000.0);
  ASSERT_EQ(nfz->rows.size(), static_cast<std::size_t>(kExposedCount));
  const ExposureStat& drop = nfz->rows[static_cast<int>(Exposed::kLinkDropped)];
  EXPECT_EQ(drop.circumstance, "link_dropped");
  EXPECT_EQ(drop.events, 15);
  EXPECT_DOUBLE_EQ(drop.event_share, 0.75);
  EXPECT_DOUBLE_EQ(drop.exposure_share, 0.1);
  EXPECT_NEAR(drop.ratio.value, 27.0, 1e-9);
  EXPECT_GT(drop.ratio.lower95, 1.0);
  EXPECT_TRUE(drop.Driver());
  EXPECT_FALSE(drop.Below());
  const ExposureStat& stale = nfz->rows[static_cast<int>(Exposed::kLinkStale)];
  EXPECT_DOUBLE_EQ(stale.event_share, 1.0);
  EXPECT_DOUBLE_EQ(stale.exposure_share, 1.0);
  EXPECT_TRUE(std::isnan(stale.ratio.value));
  EXPECT_FALSE(stale.Driver());
  // Held 99 % of the time or more: background, never a driver, whatever its interval says.
  ExposureStat almost = drop;
  almost.exposure_share = 0.995;
  EXPECT_TRUE(almost.Background());
  EXPECT_FALSE(almost.Driver());
  almost.exposure_share = 0.98;
  EXPECT_TRUE(almost.Driver());
  ASSERT_NE(collision, nullptr);
  EXPECT_EQ(collision->unit, "pair_s");
  EXPECT_EQ(collision->events, 1);
  EXPECT_EQ(collision->exposure_s, 3000.0);
  const ExposureStat& pair_drop = collision->rows[static_cast<int>(Exposed::kLinkDropped)];
  EXPECT_DOUBLE_EQ(pair_drop.exposure_share, 400.0 / 3000.0);
  EXPECT_TRUE(std::isinf(pair_drop.ratio.value));
  EXPECT_FALSE(pair_drop.Driver());  // one event: its interval reaches below 1
}

// GIVEN the test campaign flown into a store
// THEN every run has the exposure of every aircraft and pair, exported as the record schema's
// columns (JSON and CSV); a replay re-flies it bit for bit, exposure included; a changed
// exposure cell fails the row's checksum; a store of schema 3 is refused with what to do.
TEST(Exposure, TheExposureTableRoundTripsThroughStoreExportAndReplay) {
  const CampaignSpec c = LoadCampaign(kData + "mc-campaign.yaml");
  const std::string p = Temp("exposure.db");
  (void)RunCampaign(c, Options(p, 2));
  const std::vector<RunRecord> rows = Rows(p);
  ASSERT_EQ(static_cast<long>(rows.size()), c.runs);
  for (const RunRecord& r : rows) {
    ASSERT_EQ(r.exposure.size(), 4u + 6u) << r.run_id;  // the leader, 3 followers, 6 pairs
    EXPECT_EQ(r.exposure[0].who, "leader");
    EXPECT_EQ(r.exposure[4].who, "leader-F1");
    EXPECT_EQ(r.exposure[0].flown_s, r.metrics[MetricIndex("end_time_s")]);
  }
  // Serialised and read back: the same bits.
  RunRecord back;
  ASSERT_TRUE(Deserialize(Serialize(rows[3]), &back));
  std::string diff;
  EXPECT_TRUE(SameBits(rows[3], back, &diff)) << diff;
  const std::string json = TestPath("export.json");
  std::filesystem::remove(json);
  ASSERT_EQ(Cli("export " + p + " --json --out " + json), 0);
  const nlohmann::json runs = nlohmann::json::parse(Slurp(json))["runs"];
  ASSERT_EQ(runs[3]["exposure"].size(), 10u);
  for (const Column<ExposureRow>& col : kExposureColumns) {
    EXPECT_TRUE(runs[3]["exposure"][1].contains(col.name)) << col.name;
  }
  EXPECT_EQ(runs[3]["exposure"][1]["link_dropped_s"].get<double>(),
            rows[3].exposure[1].link_dropped_s);
  const std::string csv = TestPath("exposure.csv");
  std::filesystem::remove(csv);
  ASSERT_EQ(Cli("export " + p + " --csv --table exposure --out " + csv), 0);
  EXPECT_EQ(Slurp(csv).rfind("run_id,seq,a,b,who,flown_s,leader_inside_s,slot_inside_s,", 0), 0u);
  EXPECT_EQ(Cli("replay " + p + " --run 3 >/dev/null"), 0);
  // wingman stats --json: every class with events against its exposure, every row's figures.
  const std::string stats = TestPath("stats.json");
  ASSERT_EQ(Cli("stats " + p + " --json > " + stats), 0);
  const nlohmann::json x = nlohmann::json::parse(Slurp(stats))["exposure"];
  ASSERT_FALSE(x.empty());
  for (const nlohmann::json& cls : x) {
    EXPECT_GT(cls["events"].get<long>(), 0) << cls["class"];
    EXPECT_GT(cls["exposure_s"].get<double>(), 0.0) << cls["class"];
    ASSERT_EQ(cls["rows"].size(), static_cast<std::size_t>(kExposedCount));
    for (const char* key :
         {"circumstance", "events", "event_share", "exposure_s", "exposure_share", "defined",
          "rate_ratio", "lower95", "upper95", "background", "driver", "below"}) {
      EXPECT_TRUE(cls["rows"][2].contains(key)) << key;
    }
  }
  // A changed exposure cell: the row no longer matches its checksum.
  sqlite3* db = nullptr;
  ASSERT_EQ(sqlite3_open(p.c_str(), &db), SQLITE_OK);
  ASSERT_EQ(sqlite3_exec(db,
                         "UPDATE exposure SET link_dropped_s = link_dropped_s + 1 "
                         "WHERE run_id = 5 AND seq = 1",
                         nullptr, nullptr, nullptr),
            SQLITE_OK);
  ASSERT_EQ(sqlite3_exec(db, "UPDATE meta SET value = '3' WHERE key = 'schema_version'", nullptr,
                         nullptr, nullptr),
            SQLITE_OK);
  sqlite3_close(db);
  try {
    (void)Store::Open(p, true);
    FAIL() << "a schema 3 store was opened";
  } catch (const StoreError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("with store schema 3; this wingman reads schema 5"), std::string::npos) << m;
    EXPECT_NE(m.find("wingman mc CAMPAIGN --out NEW.db"), std::string::npos) << m;
  }
  ASSERT_EQ(sqlite3_open(p.c_str(), &db), SQLITE_OK);
  ASSERT_EQ(sqlite3_exec(db, "UPDATE meta SET value = '5' WHERE key = 'schema_version'", nullptr,
                         nullptr, nullptr),
            SQLITE_OK);
  sqlite3_close(db);
  RunRecord five;
  try {
    (void)Store::Open(p, true).Read(5, &five);
    FAIL() << "a changed exposure row was read";
  } catch (const StoreError& e) {
    EXPECT_NE(std::string(e.what()).find("5"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace mc
}  // namespace wingman
