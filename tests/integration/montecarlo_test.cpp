// The Monte-Carlo runner end to end: determinism across thread counts, shards and resume;
// isolation of faulty runs; store safety; statistics.

#include <fcntl.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <sqlite3.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>
#include <set>
#include <sstream>
#include <thread>

#include "campaign_runs.h"
#include "wingman/config.h"
#include "wingman/mc/runner.h"
#include "wingman/mc/stats.h"
#include "wingman/simd.h"

namespace wingman::mc {
namespace {

RunnerOptions Options(const std::string& out, int threads) {
  RunnerOptions o;
  o.out_path = out;
  o.threads = threads;
  o.progress = false;
  return o;
}

TEST(Campaign, SamplingIsAPureFunctionOfTheRunId) {
  const CampaignSpec c = LoadCampaign(kData + "mc-campaign.yaml");
  const LatinHypercube lhs = MakeLatinHypercube(c);
  const SampledRun a = SampleRun(c, lhs, 5), b = SampleRun(c, lhs, 5), d = SampleRun(c, lhs, 6);
  EXPECT_EQ(a.dispersed_json, b.dispersed_json);
  EXPECT_NE(a.dispersed_json, d.dispersed_json);
  EXPECT_EQ(a.scenario.random_run, 5u);
  // Latin hypercube: each continuous dimension has exactly one run per stratum.
  for (const auto& strata : lhs.strata) {
    std::vector<int> seen(static_cast<std::size_t>(c.runs), 0);
    for (std::uint32_t s : strata) ++seen[s];
    for (int k : seen) EXPECT_EQ(k, 1);
  }
  // Uniform dispersion within bounds, integer one integral, truncated normal within bounds.
  for (long run = 0; run < c.runs; ++run) {
    const ScenarioSpec s = SampleRun(c, lhs, run).scenario;
    EXPECT_GE(s.schedule.front().time_s, 3.0);
    EXPECT_LE(s.schedule.front().time_s, 8.0);
    EXPECT_EQ(s.spacing_m, std::floor(s.spacing_m));
    EXPECT_GE(s.leader.pos_ned_m.x(), -60.0);
    EXPECT_LE(s.leader.pos_ned_m.x(), 60.0);
    EXPECT_GT(s.disturbances.position_noise_m, 0.0);
  }
}

// A thread's runs after its first write into the scenario tree kept from the run before
// (SamplesInPlace): each run equals that run sampled first on a thread of its own, from the
// clone of the parsed scenario, with numbers, a list, a choice and overrides (the campaign's
// and the call's) written, keys the scenario lacks among them. A campaign with a generator
// always clones.
TEST(Campaign, RunsWrittenInPlaceEqualRunsSampledFromTheClone) {
  const std::string dir = TestDir();
  std::filesystem::copy_file(kData + "mc-scenario.yaml", dir + "/mc-scenario.yaml",
                             std::filesystem::copy_options::overwrite_existing);
  const std::string text =
      "scenario: mc-scenario.yaml\nruns: 12\nseed: 3\nsampling: latin_hypercube\n"
      "dispersions:\n"
      "  - {path: \"schedule[0].time_s\", dist: uniform, min: 3, max: 8}\n"
      "  - {path: \"apf.k_a\", dist: log_uniform, min: 0.7, max: 1.4}\n"
      "  - {path: \"spacing_m\", dist: uniform_int, min: 40, max: 60}\n"
      "  - {path: \"schedule[0].shape\", dist: choice, values: [vic, box, echelon_left]}\n"
      "  - {path: \"disturbances.wind_mean_ned_mps\", dist: normal, mean: [0, 1, 0],\n"
      "     sd: [2, 2, 0.1]}\n"
      "  - {path: \"leader.east_m\", dist: normal, mean: 0, sd: 5}\n"
      "overrides: {\"leader.heading_deg\": 4, \"apf.rate_hz\": 2}\n";
  std::ofstream(dir + "/in-place.yaml") << text;
  const CampaignSpec c = LoadCampaign(dir + "/in-place.yaml");
  LatinHypercube lhs = MakeLatinHypercube(c);
  for (std::vector<Override> call : {std::vector<Override>{}, std::vector<Override>(2)}) {
    if (!call.empty()) {  // the call's: a number over a draw, a text over a choice
      call[0].path = "leader.east_m";
      call[0].value = 7;
      call[1].path = "schedule[0].shape";
      call[1].text = "box";
    }
    std::vector<SampledRun> kept, alone(static_cast<std::size_t>(c.runs));
    std::vector<bool> in_place;
    std::thread([&] {
      for (long run = 0; run < c.runs; ++run) {
        in_place.push_back(SamplesInPlace(c, call));
        kept.push_back(SampleRun(c, lhs, run, call));
      }
    }).join();
    for (long run = 0; run < c.runs; ++run) {
      std::thread([&] { alone[run] = SampleRun(c, lhs, run, call); }).join();
    }
    EXPECT_FALSE(in_place[0]);
    for (long run = 1; run < c.runs; ++run) EXPECT_TRUE(in_place[run]) << run;
    const ScenarioSpec base = alone[0].scenario;
    for (long run = 0; run < c.runs; ++run) {
      SCOPED_TRACE(run);
      const ScenarioSpec &a = kept[run].scenario, &b = alone[run].scenario;
      EXPECT_EQ(kept[run].dispersed_json, alone[run].dispersed_json);
      EXPECT_EQ(a.schedule.size(), b.schedule.size());
      EXPECT_EQ(a.schedule[0].time_s, b.schedule[0].time_s);
      EXPECT_EQ(a.schedule[0].shape->name, b.schedule[0].shape->name);
      EXPECT_EQ(a.apf.k_a, b.apf.k_a);
      EXPECT_EQ(a.apf.rate_hz, 2);
      EXPECT_EQ(a.leader.heading_rad, Deg(4));
      EXPECT_EQ(a.spacing_m, b.spacing_m);
      EXPECT_EQ(a.leader.pos_ned_m, b.leader.pos_ned_m);
      EXPECT_EQ(a.leader.heading_rad, b.leader.heading_rad);
      EXPECT_EQ(a.disturbances.wind_mean_ned_mps, b.disturbances.wind_mean_ned_mps);
      for (int i = 0; i < a.followers; ++i) {
        EXPECT_EQ(a.follower_init[i].pos_ned_m, b.follower_init[i].pos_ned_m);
      }
      if (!call.empty()) {
        EXPECT_EQ(a.leader.pos_ned_m.y(), 7);
        EXPECT_EQ(a.schedule[0].shape->name, "box");
      }
      // And the runs differ where they were drawn.
      if (run > 0) {
        EXPECT_NE(a.apf.k_a, base.apf.k_a);
      }
    }
  }
  // A generator appends to a list: every run clones, also on a thread that sampled the same
  // scenario with the same writes but no generator just before.
  std::ofstream(dir + "/generated.yaml")
      << text << "generators:\n  manoeuvres: {count: [1, 1], time_s: [18, 25], "
      << "heading_change_deg: [-20, 20]}\n";
  const CampaignSpec g = LoadCampaign(dir + "/generated.yaml");
  const LatinHypercube glhs = MakeLatinHypercube(g);
  std::vector<SampledRun> after, fresh(4);
  std::thread([&] {
    for (long run = 0; run < 3; ++run) (void)SampleRun(c, lhs, run);
    EXPECT_TRUE(SamplesInPlace(c));
    for (long run = 0; run < 4; ++run) {
      EXPECT_FALSE(SamplesInPlace(g));
      after.push_back(SampleRun(g, glhs, run));
    }
  }).join();
  for (long run = 0; run < 4; ++run) {
    std::thread([&] { fresh[run] = SampleRun(g, glhs, run); }).join();
    EXPECT_EQ(after[run].dispersed_json, fresh[run].dispersed_json);
    EXPECT_EQ(after[run].scenario.schedule.size(), fresh[run].scenario.schedule.size());
    EXPECT_EQ(after[run].scenario.schedule.size(), 3u);  // the scenario's two and one generated
    EXPECT_EQ(after[run].scenario.apf.k_a, fresh[run].scenario.apf.k_a);
  }
}

TEST(Campaign, MalformedCampaignsAreLocatedErrors) {
  const std::string dir = TestDir();
  std::filesystem::copy_file(kData + "mc-scenario.yaml", dir + "/mc-scenario.yaml",
                             std::filesystem::copy_options::overwrite_existing);
  auto expect = [&](const std::string& body, const std::string& key, const std::string& frag) {
    const std::string p = dir + "/bad-campaign.yaml";
    std::ofstream(p) << "scenario: mc-scenario.yaml\nruns: 10\nseed: 1\n" << body;
    try {
      (void)LoadCampaign(p);
      ADD_FAILURE() << "accepted: " << body;
    } catch (const ConfigError& e) {
      EXPECT_EQ(e.key(), key) << e.what();
      EXPECT_NE(std::string(e.what()).find(frag), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find("bad-campaign.yaml"), std::string::npos) << e.what();
    }
  };
  expect("runz: 3\n", "runz", "unknown key");
  expect("dispersions:\n  - {path: apf.k_a, dist: gamma, min: 1, max: 2}\n", "dispersions[0].dist",
         "expected one of uniform");
  expect("dispersions:\n  - {path: apf.k_a, dist: uniform, min: 2, max: 1}\n", "dispersions[0].max",
         "min <= max");
  expect("dispersions:\n  - {path: \"schedule[9].time_s\", dist: uniform, min: 1, max: 2}\n",
         "dispersions[0].path", "no entry [9]");
  expect("dispersions:\n  - {path: spacing_m, dist: uniform, min: -50, max: -40}\n",
         "dispersions[0].path", "spacing_m: expected a number in (0, 100000]");
  expect("sampling: sobol\n", "sampling", "random, latin_hypercube");
  expect("requirements:\n  - {metric: collision, stat: probability}\n", "requirements[0].max",
         "give min, max or both");
  // Selectors that match nothing are errors, not passes.
  auto req = [](const std::string& r) {
    return "requirements:\n  - {" + r + ", stat: probability_upper95, max: 0.01}\n";
  };
  expect(req("metric: collision, pair: F1-F9"), "requirements[0].pair", "F1 ... F3");
  expect(req("metric: collision, who: F5"), "requirements[0].who", "F1 ... F3");
  expect(req("metric: stalled, who: leader"), "requirements[0].who", "never stalls");
  expect(req("metric: nfz_incursion, who: followers"), "requirements[0].metric", "no no-fly zone");
  expect(req("metric: obstacle_contact"), "requirements[0].metric", "no obstacle");
  expect(req("metric: collision, phase: avoidance"), "requirements[0].phase", "nothing to avoid");
  expect(req("metric: collision, phase: landing"), "requirements[0].phase", "join_up");
  expect(req("metric: collision, while: leader_inside"), "requirements[0].while", "no-fly zones");
  expect(req("metric: collision, object: x"), "requirements[0].object", "only nfz_incursion");
  expect(req("metric: min_separation_m, who: leader"), "requirements[0].metric",
         "not an event class");
}

TEST(Stats, SelectorsCountTheFollowersAndTheLeaderApart) {
  // Run 0: the leader inside a zone, F1 following it in; run 1: F2 inside alone; run 2: none.
  auto event = [](int a, bool leader_inside) {
    EventRow e;
    e.kind = "nfz_entry";
    e.a = a;
    e.object = "z";
    e.phase = "steady";
    e.leader_inside = leader_inside;
    return e;
  };
  std::vector<RunRecord> rows(3);
  for (int i = 0; i < 3; ++i) {
    rows[i].run_id = i;
    rows[i].status = "ok";
    rows[i].metrics.fill(0.0);
  }
  rows[0].events = {event(0, true), event(1, true)};
  rows[1].events = {event(2, false)};
  Requirement outside{"nfz_incursion", "probability", std::nullopt, 0.0, {}, "x"};
  outside.select.while_ = {"leader_outside"};
  const CampaignStats s = ComputeStats(rows, {outside});
  auto p = [&](const std::string& label) {
    for (const EventStat& e : s.events) {
      if (e.Label() == label) return e.events;
    }
    ADD_FAILURE() << "no " << label;
    return -1L;
  };
  EXPECT_EQ(p("nfz_incursion | who=followers"), 2);  // runs 0 and 1
  EXPECT_EQ(p("nfz_incursion | who=leader"), 1);     // run 0, apart
  const auto g = EvaluateRequirements(s, {outside});
  ASSERT_EQ(g.size(), 1u);
  EXPECT_TRUE(g[0].known);
  EXPECT_EQ(g[0].value, 1.0 / 3.0);  // run 1 only: in run 0 the leader was inside
  EXPECT_FALSE(g[0].pass);
  bool by_who = false;
  for (const EventBreakdown& b : s.breakdown) {
    if (b.name != "nfz_incursion" || b.by != "who") continue;
    by_who = true;
    ASSERT_EQ(b.rows.size(), 3u);  // F1, F2, leader
    EXPECT_EQ(b.rows[2].selector, "who=leader");
    EXPECT_EQ(b.rows[2].events, 1);
  }
  EXPECT_TRUE(by_who);
}

TEST(Store, AFileWithoutTablesAtTheOutputIsFinishedByTheRun) {
  // What a kill in the first milliseconds of an older wingman left: an SQLite file, no tables.
  const CampaignSpec c = LoadCampaign(kData + "mc-campaign.yaml");
  const std::string p = Temp("tableless.db");
  sqlite3* db = nullptr;
  ASSERT_EQ(sqlite3_open(p.c_str(), &db), SQLITE_OK);
  ASSERT_EQ(sqlite3_exec(db, "PRAGMA journal_mode=WAL", nullptr, nullptr, nullptr), SQLITE_OK);
  sqlite3_close(db);
  ASSERT_TRUE(Store::HoldsNothing(p));
  const RunnerSummary r = RunCampaign(c, Options(p, 2));
  EXPECT_EQ(r.executed, c.runs);
  EXPECT_EQ(static_cast<long>(Rows(p).size()), c.runs);
  EXPECT_FALSE(Store::HoldsNothing(p));
  // A store with rows is never taken for an empty one.
  EXPECT_FALSE(std::filesystem::exists(p + ".creating-" + std::to_string(::getpid())));
}

TEST(Store, ADamagedStoreIsRefusedWithHowToRecover) {
  const CampaignSpec c = LoadCampaign(kData + "mc-campaign.yaml");
  const std::string p = Temp("damaged.db");
  (void)RunCampaign(c, Options(p, 2));
  {
    // Overwrite 16 bytes of the second page's header (a b-tree page of the store).
    std::fstream f(p, std::ios::in | std::ios::out | std::ios::binary);
    f.seekp(4096);
    f.write("\x0d\xff\xff\xff\xff\xff\xff\xff\xff\xff\xff\xff\xff\xff\xff\xff", 16);
  }
  try {
    (void)Store::Open(p, true);
    FAIL() << "a damaged store was opened";
  } catch (const StoreError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("damaged (quick_check"), std::string::npos) << m;
    EXPECT_NE(m.find(".recover"), std::string::npos) << m;
  }
  EXPECT_THROW((void)RunCampaign(c, Options(p, 2)), StoreError);  // not "resumed"
}

void Sql(const std::string& path, const std::string& sql) {
  sqlite3* db = nullptr;
  ASSERT_EQ(sqlite3_open(path.c_str(), &db), SQLITE_OK);
  ASSERT_EQ(sqlite3_exec(db, sql.c_str(), nullptr, nullptr, nullptr), SQLITE_OK) << sql;
  sqlite3_close(db);
}

TEST(Store, ChangedValuesFailTheirChecksumAndNameTheRuns) {
  const CampaignSpec c = LoadCampaign(kData + "mc-campaign.yaml");
  const std::string p = Temp("tampered.db");
  (void)RunCampaign(c, Options(p, 2));
  EXPECT_EQ(Store::Open(p, true).Verify(), c.runs);
  EXPECT_EQ(Cli("verify " + p + " --replay 0.25 >/dev/null"), 0);  // 6 runs replayed, same bits
  // A payload value changed behind SQLite's back (its own check passes).
  Sql(p, "UPDATE runs SET saturation_fraction = -2.5e262 WHERE run_id = 3");
  try {
    (void)Store::Open(p, true).ReadAll();
    FAIL() << "a changed row was read";
  } catch (const StoreError& e) {
    EXPECT_NE(std::string(e.what()).find("run 3 do not match"), std::string::npos) << e.what();
  }
  EXPECT_EQ(Cli("stats " + p + " >/dev/null 2>&1"), 2);
  EXPECT_EQ(Cli("verify " + p + " >/dev/null 2>&1"), 2);
  EXPECT_THROW((void)RunCampaign(c, Options(p, 2)), StoreError);  // no resume on top of it
  // An event's value, and the campaign record.
  const std::string q = Temp("tampered-events.db");
  (void)RunCampaign(c, Options(q, 2));
  Sql(q, "UPDATE events SET worst = worst + 1 WHERE rowid = (SELECT min(rowid) FROM events)");
  EXPECT_THROW((void)Store::Open(q, true).ReadAll(), StoreError);
  const std::string r = Temp("tampered-meta.db");
  (void)RunCampaign(c, Options(r, 2));
  Sql(r, "UPDATE meta SET value = '8' WHERE key = 'seed'");
  try {
    (void)Store::Open(r, true);
    FAIL() << "a store with a changed campaign record was opened";
  } catch (const StoreError& e) {
    EXPECT_NE(std::string(e.what()).find("campaign record"), std::string::npos) << e.what();
  }
}

TEST(Store, AStoreOfAnOlderSchemaIsRefusedWithWhatToDo) {
  const std::string p = Temp("old.db");
  { Store s = Store::Create(p, {{"format", "wingman-campaign 1"}, {"wingman_version", "0.0.9"}}); }
  sqlite3* db = nullptr;
  ASSERT_EQ(sqlite3_open(p.c_str(), &db), SQLITE_OK);
  ASSERT_EQ(
      sqlite3_exec(db, "DELETE FROM meta WHERE key = 'schema_version'", nullptr, nullptr, nullptr),
      SQLITE_OK);
  sqlite3_close(db);
  try {
    (void)Store::Open(p, true);
    FAIL() << "an old store was opened";
  } catch (const StoreError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("wingman 0.0.9 with store schema 1"), std::string::npos) << m;
    EXPECT_NE(m.find("wingman mc CAMPAIGN --out NEW.db"), std::string::npos) << m;
  }
}

TEST(Runner, OneAndTwoThreadsGiveTheSameBits) {
  const CampaignSpec c = LoadCampaign(kData + "mc-campaign.yaml");
  const std::string one = Temp("one.db"), two = Temp("two.db");
  const RunnerSummary s1 = RunCampaign(c, Options(one, 1));
  const RunnerSummary s2 = RunCampaign(c, Options(two, 2));
  EXPECT_EQ(s1.executed, c.runs);
  EXPECT_EQ(s2.executed, c.runs);
  const auto a = Rows(one), b = Rows(two);
  ASSERT_EQ(static_cast<long>(a.size()), c.runs);
  ExpectSameRows(a, b);
  int ok = 0;
  std::size_t events = 0;
  for (const RunRecord& r : a) {
    ok += r.status == "ok";
    events += r.events.size();
    EXPECT_FALSE(r.pairs.empty());
  }
  EXPECT_GT(ok, 20);
  EXPECT_GT(events, 0u);  // the rows compared above carry events
  // Running the same command again resumes: nothing left to do.
  const RunnerSummary again = RunCampaign(c, Options(two, 2));
  EXPECT_EQ(again.executed, 0);
  EXPECT_EQ(again.skipped, c.runs);
}

// The store of a campaign flown on each SIMD path this CPU runs, at 2 threads: the same rows.
TEST(Runner, EverySimdPathStoresTheSameBits) {
  const CampaignSpec c = LoadCampaign(kData + "mc-campaign.yaml");
  const SimdPath active = ActiveSimdPath();
  SetSimdPath(SimdPath::kScalar);
  const std::string scalar = Temp("simd-scalar.db");
  ASSERT_EQ(RunCampaign(c, Options(scalar, 2)).executed, c.runs);
  const auto want = Rows(scalar);
  for (SimdPath p : SupportedSimdPaths()) {
    if (p == SimdPath::kScalar) continue;
    SCOPED_TRACE(SimdPathName(p));
    SetSimdPath(p);
    const std::string db = Temp(std::string("simd-") + SimdPathName(p) + ".db");
    ASSERT_EQ(RunCampaign(c, Options(db, 2)).executed, c.runs);
    ExpectSameRows(want, Rows(db));
  }
  SetSimdPath(active);
}

// Runs flown side by side (ExecuteRuns: one SimulateBatch, its lanes shared) give each run's
// record flown alone, on every SIMD path (runs leaving a batch early: Lanes.RunsSideBySide...).
TEST(Runner, RunsFlownSideBySideAreTheRunsFlownAlone) {
  const CampaignSpec c = LoadCampaign(kData + "mc-campaign.yaml");
  const RunContext ctx = MakeRunContext(c);
  // The campaign's runs do fly together (else this would compare ExecuteRun with itself).
  EXPECT_TRUE(
      FlyTogether(SampleRun(c, ctx.lhs, 0).scenario, SampleRun(c, ctx.lhs, 5).scenario, ctx.plant));
  std::vector<long> ids(c.runs);
  for (long i = 0; i < c.runs; ++i) ids[i] = i;
  const SimdPath active = ActiveSimdPath();
  for (SimdPath p : SupportedSimdPaths()) {
    SCOPED_TRACE(SimdPathName(p));
    SetSimdPath(p);
    std::vector<RunRecord> alone;
    for (long id : ids) alone.push_back(ExecuteRun(c, ctx, id));
    const std::vector<RunRecord> together = ExecuteRuns(c, ctx, ids);
    ExpectSameRows(alone, together);
  }
  SetSimdPath(active);
}

TEST(Runner, ShardsMergedEqualTheWholeCampaign) {
  const CampaignSpec c = LoadCampaign(kData + "mc-campaign.yaml");
  const std::string whole = Temp("whole.db"), s1 = Temp("s1.db"), s2 = Temp("s2.db"),
                    s3 = Temp("s3.db"), merged = Temp("merged.db");
  (void)RunCampaign(c, Options(whole, 2));
  for (int k = 1; k <= 3; ++k) {
    RunnerOptions o = Options(k == 1 ? s1 : k == 2 ? s2 : s3, 1);
    o.shard_k = k;
    o.shard_n = 3;
    const RunnerSummary s = RunCampaign(c, o);
    EXPECT_EQ(s.planned, c.runs / 3);
  }
  const std::string cmd = std::string(WINGMAN_BINARY) + " merge " + merged + " " + s1 + " " + s2 +
                          " " + s3 + " >/dev/null";
  ASSERT_EQ(std::system(cmd.c_str()), 0);
  ExpectSameRows(Rows(whole), Rows(merged));
  // Duplicates are refused and the output is never overwritten.
  const std::string dup = Temp("dup.db");
  const std::string twice =
      std::string(WINGMAN_BINARY) + " merge " + dup + " " + s1 + " " + s1 + " 2>/dev/null";
  EXPECT_NE(std::system(twice.c_str()), 0);
  const std::string again =
      std::string(WINGMAN_BINARY) + " merge " + merged + " " + s1 + " 2>/dev/null";
  EXPECT_NE(std::system(again.c_str()), 0);
  ExpectSameRows(Rows(whole), Rows(merged));
}

// A store holding scattered rows (holes at the start, in the middle and at the end of the
// shard) resumes by running exactly the missing ids: stored rows are never re-run (their
// marker message survives), and the result equals an uninterrupted campaign.
TEST(Runner, ResumeWithHolesRunsExactlyTheMissingIds) {
  const CampaignSpec c = LoadCampaign(kData + "mc-campaign.yaml");
  const std::string whole = Temp("whole.db");
  (void)RunCampaign(c, Options(whole, 2));
  const auto all = Rows(whole);
  ASSERT_EQ(static_cast<long>(all.size()), c.runs);
  const std::set<long> kept = {1, 2, 3, 6, 7, 8, 9, 10, 15, 16, 17, 20, 21, 22};
  for (const auto& [k, n] : std::vector<std::pair<int, int>>{{1, 1}, {2, 3}}) {
    const std::string out = Temp("holes" + std::to_string(k) + ".db");
    std::vector<RunRecord> stored;
    long shard_runs = 0;
    for (RunRecord r : all) {
      if (!InShard(r.run_id, k, n)) continue;
      ++shard_runs;
      if (!kept.count(r.run_id)) continue;
      r.message = "kept";
      stored.push_back(r);
    }
    {
      Store st = Store::Create(out, CampaignMeta(c, k, n));
      st.Write(stored);
    }
    RunnerOptions o = Options(out, 2);
    o.shard_k = k;
    o.shard_n = n;
    const RunnerSummary s = RunCampaign(c, o);
    EXPECT_EQ(s.planned, shard_runs) << "shard " << k << "/" << n;
    EXPECT_EQ(s.skipped, static_cast<long>(stored.size())) << "shard " << k << "/" << n;
    EXPECT_EQ(s.executed, shard_runs - static_cast<long>(stored.size()));
    const auto rows = Rows(out);
    ASSERT_EQ(static_cast<long>(rows.size()), shard_runs) << "shard " << k << "/" << n;
    for (const RunRecord& r : rows) {
      ASSERT_TRUE(InShard(r.run_id, k, n)) << r.run_id;
      const RunRecord& want = all[static_cast<std::size_t>(r.run_id)];
      if (kept.count(r.run_id)) {
        EXPECT_EQ(r.message, "kept") << "stored run " << r.run_id << " was run again";
      } else {
        std::string diff;
        EXPECT_TRUE(SameBits(r, want, &diff)) << "run " << r.run_id << ": " << diff;
      }
    }
  }
  // --rerun-failed: stored error/timeout rows run again in the campaign, crashed ones in a
  // child process; every other stored row is kept.
  const std::string out = Temp("failed.db");
  std::vector<RunRecord> stored;
  for (RunRecord r : all) {
    if (!kept.count(r.run_id)) continue;
    r.message = "kept";
    if (r.run_id == 2 || r.run_id == 9) r.status = "error";
    if (r.run_id == 16) r.status = "timeout";
    if (r.run_id == 7 || r.run_id == 21) r.status = "crashed";
    stored.push_back(r);
  }
  {
    Store st = Store::Create(out, CampaignMeta(c, 1, 1));
    st.Write(stored);
  }
  RunnerOptions o = Options(out, 2);
  o.rerun_failed = true;
  const RunnerSummary s = RunCampaign(c, o);
  EXPECT_EQ(s.skipped, static_cast<long>(kept.size()) - 5);
  EXPECT_EQ(s.executed, c.runs - static_cast<long>(kept.size()) + 5);
  const auto rows = Rows(out);
  ASSERT_EQ(static_cast<long>(rows.size()), c.runs);
  for (const RunRecord& r : rows) {
    const bool redo =
        r.run_id == 2 || r.run_id == 9 || r.run_id == 16 || r.run_id == 7 || r.run_id == 21;
    if (kept.count(r.run_id) && !redo) {
      EXPECT_EQ(r.message, "kept") << "stored run " << r.run_id << " was run again";
    } else {
      std::string diff;
      EXPECT_TRUE(SameBits(r, all[static_cast<std::size_t>(r.run_id)], &diff))
          << "run " << r.run_id << ": " << diff;
    }
  }
}

TEST(Runner, ADifferentCampaignOnAnExistingStoreIsRefused) {
  const CampaignSpec c = LoadCampaign(kData + "mc-campaign.yaml");
  const std::string out = Temp("store.db");
  (void)RunCampaign(c, Options(out, 2));
  const auto before = Rows(out);
  CampaignSpec other = c;
  other.seed = 8;
  other.text += "\n# changed\n";
  other.hash = Fnv1a64(other.text + '\0' + other.scenario_text);
  EXPECT_THROW((void)RunCampaign(other, Options(out, 2)), StoreError);
  ExpectSameRows(before, Rows(out));
}

TEST(Runner, InjectedFaultsAreRecordedAndTheRestComplete) {
  CampaignSpec c = LoadCampaign(kData + "mc-campaign.yaml");
  c.faults.throw_runs = {3};
  c.faults.nan_runs = {5};
  c.faults.hang_runs = {7};
  c.wall_budget_s = 0.5;
  const std::string out = Temp("faults.db");
  const RunnerSummary s = RunCampaign(c, Options(out, 2));
  EXPECT_EQ(s.executed, c.runs);
  const auto rows = Rows(out);
  ASSERT_EQ(static_cast<long>(rows.size()), c.runs);
  EXPECT_EQ(rows[3].status, "error");
  EXPECT_NE(rows[3].message.find("injected fault"), std::string::npos);
  EXPECT_EQ(rows[5].status, "non_finite");
  EXPECT_NE(rows[5].message.find("non-finite"), std::string::npos);
  EXPECT_EQ(rows[7].status, "timeout");
  EXPECT_NE(rows[7].message.find("wall-clock budget"), std::string::npos);
  int ok = 0;
  for (const RunRecord& r : rows) ok += r.status == "ok";
  EXPECT_GE(ok, c.runs - 4);
}

TEST(Runner, ARunThatCrashesTheProcessIsRecordedAfterARestart) {
  const std::string dir = TestDir();
  std::filesystem::copy_file(kData + "mc-scenario.yaml", dir + "/mc-scenario.yaml",
                             std::filesystem::copy_options::overwrite_existing);
  std::ifstream in(kData + "mc-campaign.yaml");
  std::stringstream text;
  text << in.rdbuf() << "test_faults: {crash: [4]}\n";
  const std::string camp = dir + "/crash-campaign.yaml";
  std::ofstream(camp) << text.str();
  const std::string out = Temp("crash.db");
  // First start: run 4 aborts the whole process.
  EXPECT_NE(Cli("mc " + camp + " --out " + out + " --threads 1 --quiet >/dev/null 2>&1"), 0);
  // Restart: run 4 is found in flight, re-run in a child, confirmed and recorded as crashed;
  // the campaign completes.
  EXPECT_EQ(Cli("mc " + camp + " --out " + out + " --threads 2 --quiet >/dev/null 2>&1"), 0);
  const auto rows = Rows(out);
  ASSERT_EQ(rows.size(), 24u);
  EXPECT_EQ(rows[4].status, "crashed");
  for (const RunRecord& r : rows) {
    if (r.run_id != 4) {
      EXPECT_NE(r.status, "crashed");
    }
  }
}

TEST(Runner, KilledAndResumedEqualsUninterrupted) {
  const std::string camp = LongCampaign("long", 1000);
  const std::string whole = Temp("whole.db"), killed = Temp("killed.db");
  ASSERT_EQ(Cli("mc " + camp + " --out " + whole + " --threads 2 --quiet >/dev/null"), 0);
  // Start, SIGKILL mid-campaign (after the first batches are committed), resume.
  const pid_t pid = fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    execl(WINGMAN_BINARY, WINGMAN_BINARY, "mc", camp.c_str(), "--out", killed.c_str(), "--threads",
          "2", "--quiet", static_cast<char*>(nullptr));
    _exit(127);
  }
  WaitForRows(killed);  // the first batch is committed: the kill lands mid-campaign
  kill(pid, SIGKILL);
  int status = 0;
  waitpid(pid, &status, 0);
  EXPECT_TRUE(WIFSIGNALED(status));
  const long stored_at_kill =
      std::filesystem::exists(killed) ? static_cast<long>(Rows(killed).size()) : 0;
  EXPECT_LT(stored_at_kill, 1000);  // it really was interrupted
  ASSERT_EQ(Cli("mc " + camp + " --out " + killed + " --threads 2 --quiet >/dev/null"), 0);
  ExpectSameRows(Rows(whole), Rows(killed));
}

TEST(Runner, SigintStopsDispatchingKeepsWhatFinishedAndSaysHowToResume) {
  const std::string camp = LongCampaign("int", 2000), out = Temp("int.db"), err = Temp("int.err");
  const pid_t pid = fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    const int fd = ::open(err.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    dup2(fd, 2);
    execl(WINGMAN_BINARY, WINGMAN_BINARY, "mc", camp.c_str(), "--out", out.c_str(), "--threads",
          "2", "--quiet", static_cast<char*>(nullptr));
    _exit(127);
  }
  WaitForRows(out);
  kill(pid, SIGINT);
  int status = 0;
  waitpid(pid, &status, 0);
  ASSERT_TRUE(WIFEXITED(status));
  EXPECT_EQ(WEXITSTATUS(status), 3);
  std::ifstream e(err);
  std::stringstream msg;
  msg << e.rdbuf();
  EXPECT_NE(msg.str().find("Resume with:"), std::string::npos) << msg.str();
  EXPECT_NE(msg.str().find("--out '" + out + "'"), std::string::npos) << msg.str();
  const auto rows = Rows(out);
  EXPECT_GT(rows.size(), 0u);
  EXPECT_LT(rows.size(), 2000u);
  for (const RunRecord& r : rows) EXPECT_EQ(r.status, "ok") << r.run_id;
}

TEST(Runner, ReplayReproducesAStoredRunBitwise) {
  const std::string out = Temp("replay.db");
  ASSERT_EQ(Cli("mc " + kData + "mc-campaign.yaml --out " + out + " --quiet >/dev/null"), 0);
  EXPECT_EQ(Cli("replay " + out + " --run 11 >/dev/null"), 0);
  EXPECT_EQ(Cli("replay " + out + " --run 999 >/dev/null 2>&1"), 2);
}

#ifdef WINGMAN_MPIEXEC
TEST(Runner, MpiModeEqualsThreadedMode) {
  const std::string mpi = Temp("mpi.db"), threaded = Temp("threaded.db");
  const std::string camp = kData + "mc-campaign.yaml";
  ASSERT_EQ(Cli("mc " + camp + " --out " + threaded + " --threads 2 --quiet >/dev/null"), 0);
  // Two local ranks (rank 0 dispatches, rank 1 runs); root needs OpenMPI's consent.
  const std::string cmd =
      std::string("OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1 ") + WINGMAN_MPIEXEC +
      " --oversubscribe -np 2 " + WINGMAN_BINARY + " mc " + camp + " --out " + mpi +
      " --mpi >/dev/null";
  const int rc = std::system(cmd.c_str());
  ASSERT_TRUE(WIFEXITED(rc) && WEXITSTATUS(rc) == 0) << cmd;
  ExpectSameRows(Rows(threaded), Rows(mpi));
}

// A worker rank killed mid-campaign (SIGKILL, through the WINGMAN_TEST_MPI_KILL hook: rank 2
// dies when handed its second batch of run ids, after sending one: early, so that a loaded
// machine cannot let rank 1 finish the campaign first): Open MPI ends the job, rank 0 commits
// what it received and says so, the job exits nonzero, and a resume without MPI completes the
// campaign with the rows of an uninterrupted run.
TEST(Runner, MpiRankKilledStopsTheJobResumably) {
  const std::string mpi = Temp("killed.db"), threaded = Temp("threaded.db"), err = Temp("err");
  const std::string camp = kData + "mc-campaign.yaml";
  ASSERT_EQ(Cli("mc " + camp + " --out " + threaded + " --threads 2 --quiet >/dev/null"), 0);
  const std::string cmd = std::string(
                              "OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1 "
                              "WINGMAN_TEST_MPI_KILL=2:1 ") +
                          WINGMAN_MPIEXEC + " --oversubscribe -np 3 " + WINGMAN_BINARY + " mc " +
                          camp + " --out " + mpi + " --mpi >/dev/null 2>" + err;
  const int rc = std::system(cmd.c_str());
  std::ifstream in(err);
  std::stringstream text;
  text << in.rdbuf();
  const std::string said = text.str();
  EXPECT_TRUE(WIFEXITED(rc) && WEXITSTATUS(rc) != 0) << cmd << "\n" << said;
  EXPECT_NE(said.find("wingman mc --mpi: the MPI job was stopped before the campaign finished"),
            std::string::npos)
      << said;
  EXPECT_NE(said.find("In flight and not stored (run again on resume): run"), std::string::npos)
      << said;
  EXPECT_NE(said.find("Resume with the same command, or without MPI:\n  wingman mc '" + camp +
                      "' --out '" + mpi + "'"),
            std::string::npos)
      << said;
  const std::size_t stored = Rows(mpi).size();
  EXPECT_GE(stored, 1u);  // rank 2's result, at least
  EXPECT_LT(stored, 24u);
  // The store is whole: every row's checksum, SQLite's check.
  EXPECT_EQ(Cli("verify " + mpi + " --replay 0 >/dev/null"), 0);
  ASSERT_EQ(Cli("mc " + camp + " --out " + mpi + " --quiet >/dev/null"), 0);
  ExpectSameRows(Rows(threaded), Rows(mpi));
}
#endif

TEST(Stats, ClopperPearsonKnownValues) {
  double lo, hi;
  ClopperPearson(0, 10, &lo, &hi);
  EXPECT_EQ(lo, 0.0);
  EXPECT_NEAR(hi, 1.0 - std::pow(0.025, 0.1), 1e-12);  // zero events: 1 - (a/2)^(1/n)
  ClopperPearson(10, 10, &lo, &hi);
  EXPECT_NEAR(lo, std::pow(0.025, 0.1), 1e-12);
  EXPECT_EQ(hi, 1.0);
  ClopperPearson(5, 100, &lo, &hi);  // tabulated: [0.01643, 0.11284]
  EXPECT_NEAR(lo, 0.01643, 5e-5);
  EXPECT_NEAR(hi, 0.11284, 5e-5);
}

// The MPI runner's messages: a batch's records framed one after the other. They read back to
// the same bytes; every truncation reads back as the whole records before it, or is refused;
// a length past the end is refused.
TEST(Record, BatchMessagesReadBackExactlyAndRefuseDamage) {
  std::vector<RunRecord> records;
  for (int i = 0; i < 3; ++i) {
    RunResult r;
    r.metrics.pairs = {{0, 1, 10.0 + i, 0.5 * i}};
    r.metrics.min_separation = r.metrics.pairs[0];
    r.metrics.rms_formation_error_m = std::numeric_limits<double>::quiet_NaN();
    Event e;
    e.kind = EventKind::kSeparation;
    e.a = 0;
    e.b = 1;
    e.worst = 3.0 + i;
    for (int k = 0; k < i; ++k) r.metrics.events.push_back(e);
    r.steps = 10 * i;
    records.push_back(MakeRecord(40 + i, ScenarioSpec{}, r, 0.25 * i, "{\"k\": 1}"));
  }
  const std::string message = SerializeBatch(records);
  std::vector<RunRecord> back;
  ASSERT_TRUE(DeserializeBatch(message, &back));
  ASSERT_EQ(back.size(), records.size());
  std::set<std::size_t> ends = {0};
  std::size_t end = 0;
  for (std::size_t k = 0; k < records.size(); ++k) {
    EXPECT_EQ(Serialize(back[k]), Serialize(records[k])) << k;
    end += 8 + Serialize(records[k]).size();
    ends.insert(end);
  }
  ASSERT_EQ(end, message.size());
  for (std::size_t n = 0; n < message.size(); ++n) {
    const bool whole = ends.count(n) > 0;
    ASSERT_EQ(DeserializeBatch(message.substr(0, n), &back), whole) << n;
    if (whole) {
      EXPECT_EQ(back.size(), static_cast<std::size_t>(std::distance(ends.begin(), ends.find(n))));
    }
  }
  std::string long_length = message;
  long_length[7] = static_cast<char>(0x7f);  // the first record's length, far past the end
  EXPECT_FALSE(DeserializeBatch(long_length, &back));
  EXPECT_TRUE(DeserializeBatch("", &back));
  EXPECT_TRUE(back.empty());
}

TEST(Stats, QuantilesAndGate) {
  std::vector<RunRecord> rows;
  for (int i = 0; i < 1000; ++i) {
    RunResult r;
    r.metrics.pairs = {{0, 1, static_cast<double>(i), 0}};
    r.metrics.min_separation = r.metrics.pairs[0];
    if (i < 15) {  // the simulator's separation events below the default 15 m
      Event e;
      e.kind = EventKind::kSeparation;
      e.a = 0;
      e.b = 1;
      e.worst = i;
      r.metrics.events.push_back(e);
    }
    r.steps = 10;
    rows.push_back(MakeRecord(i, ScenarioSpec{}, r, 0.0, "{}"));
  }
  const CampaignStats s = ComputeStats(rows);
  const MetricStat* sep = nullptr;
  for (const MetricStat& m : s.metrics) {
    if (m.name == std::string("min_separation_m")) sep = &m;
  }
  ASSERT_NE(sep, nullptr);
  EXPECT_EQ(sep->n, 1000);
  EXPECT_NEAR(sep->mean, 499.5, 1e-9);
  EXPECT_NEAR(sep->quantiles[2].value, 499.5, 1e-9);  // median
  EXPECT_LE(sep->quantiles[0].lower95, sep->quantiles[0].value);
  EXPECT_GE(sep->quantiles[0].upper95, sep->quantiles[0].value);
  EXPECT_NEAR(sep->quantiles[0].value, 9.99, 1e-9);
  std::vector<Requirement> reqs = {
      {"min_separation_m", "p1", 5.0, std::nullopt, {}, "x"},
      {"separation_below_threshold", "probability", std::nullopt, 0.01, {}, "y"},
      {"no_such_metric", "p1", 0.0, std::nullopt, {}, "z"}};
  const auto g = EvaluateRequirements(s, reqs);
  EXPECT_TRUE(g[0].pass);
  EXPECT_FALSE(g[1].pass);  // 15 of 1000 below 15 m
  EXPECT_FALSE(g[2].pass);
  EXPECT_FALSE(g[2].known);
  const std::string xml = JUnitXml("t", g);
  EXPECT_NE(xml.find("tests=\"3\" failures=\"2\""), std::string::npos);
}

// The runs that never reached a shape they were ordered: of the ok runs with a shape ordered
// after the start, those that did not reach every one (a failed run and a run with no shape
// ordered are not among them), counted in the times to formation as "never" (beyond every
// bound), never left out of their quantiles, and as a share with its requirement.
TEST(Stats, RunsThatNeverReachTheirShapesAreCountedBesideTheTimeToFormation) {
  std::vector<RunRecord> rows;
  for (int i = 0; i < 100; ++i) {
    RunResult r;
    r.steps = 10;
    r.metrics.formations.push_back({"wall", 0.0, 0.0, {}});
    if (i % 10 != 9) r.metrics.formations.push_back({"vic", 5.0, std::nullopt, {}});
    if (i % 10 < 7) r.metrics.formations.back().reached_after_s = 10.0 + i;
    if (i % 10 == 7 || i % 10 == 8) {  // the follower that missed it, as Simulate records it
      Event e;
      e.kind = EventKind::kFormationUnreached;
      e.a = 2;
      e.object = 1;
      r.metrics.events.push_back(e);
    }
    if (i == 0) r.status = RunStatus::kEnvelope;
    rows.push_back(MakeRecord(i, ScenarioSpec{}, r, 0.0, "{}"));
  }
  const CampaignStats s = ComputeStats(rows);
  const EventStat* unreached = nullptr;
  for (const EventStat& e : s.events) {
    if (e.name == "formation_unreached") unreached = &e;
  }
  ASSERT_NE(unreached, nullptr);
  EXPECT_EQ(unreached->n, 89);       // 100 less the failed run less the ten without an order
  EXPECT_EQ(unreached->events, 20);  // i % 10 in {7, 8}
  for (const MetricStat& m : s.metrics) {
    for (const char* name : {"time_to_formation_max_s", "time_to_formation_mean_s"}) {
      if (m.name != std::string(name) && m.name != ShapeTimeMetric("vic")) continue;
      EXPECT_EQ(m.n, 89) << name;  // the 69 that reached every shape and the 20 that did not
      EXPECT_EQ(m.never, 20) << name;
      EXPECT_TRUE(std::isinf(m.max)) << name;
      EXPECT_EQ(m.min, 11.0) << name;                            // run 1's 10 + 1 s
      EXPECT_TRUE(std::isinf(m.quantiles[4].value)) << name;     // p95: 20 of 89 are never
      EXPECT_TRUE(std::isfinite(m.quantiles[2].value)) << name;  // p50: 69 of 89 reached
    }
  }
  const std::optional<double> none;
  const auto g =
      EvaluateRequirements(s, {{"formation_unreached", "probability_upper95", none, 0.1, {}, "x"},
                               {"time_to_formation_max_s", "p95", none, 1e9, {}, "x"},
                               {"time_to_formation_max_s", "p50", none, 120, {}, "x"},
                               {"time_to_formation_max_s", "mean", none, 1e9, {}, "x"},
                               {"time_to_formation_max_s", "min", 0.0, none, {}, "x"}});
  ASSERT_EQ(g.size(), 5u);
  for (const GateResult& r : g) ASSERT_TRUE(r.known) << r.text;
  EXPECT_FALSE(g[0].pass);
  EXPECT_NE(g[0].text.find("20 of 89"), std::string::npos) << g[0].text;
  // No bound holds a run that never formed up: p95 fails however large the bound.
  EXPECT_FALSE(g[1].pass);
  EXPECT_NE(g[1].text.find("(n = 89, 20 never = 22.5 %) = never > 1e+09: FAIL"), std::string::npos)
      << g[1].text;
  EXPECT_TRUE(g[2].pass) << g[2].text;
  EXPECT_FALSE(g[3].pass) << g[3].text;  // a mean with "never" among the runs is never
  EXPECT_TRUE(g[4].pass) << g[4].text;
}

}  // namespace
}  // namespace wingman::mc
