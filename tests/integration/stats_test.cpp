// Campaign statistics on constructed records: event selectors, Clopper-Pearson, quantiles
// and the gate, and runs that never reach their shapes.

#include <gtest/gtest.h>

#include <cmath>
#include <optional>
#include <string>
#include <vector>

#include "wingman/mc/record.h"
#include "wingman/mc/stats.h"

namespace wingman::mc {
namespace {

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
  // A bound these runs cannot show even with no event: 0 collisions in 1000 give an upper 95 %
  // limit of 0.0037 > 0.001; the FAIL says so, with the 3,688 runs that would (the least n with
  // 1 - 0.025^(1/n) <= 0.001).
  const auto c =
      EvaluateRequirements(s, {{"collision", "probability_upper95", std::nullopt, 0.001, {}, "c"},
                               {"collision", "probability_upper95", std::nullopt, 0.01, {}, "d"}});
  EXPECT_FALSE(c[0].pass);
  EXPECT_NE(c[0].text.find("cannot pass on 1000 runs"), std::string::npos) << c[0].text;
  EXPECT_NE(c[0].text.find("it needs 3688)"), std::string::npos) << c[0].text;
  EXPECT_TRUE(c[1].pass);
  EXPECT_EQ(c[1].text.find("cannot pass"), std::string::npos) << c[1].text;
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
