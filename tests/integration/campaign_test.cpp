// Campaigns: sampling as a pure function of the run id, sampling in place equal to sampling
// from the clone, and the located errors of malformed campaigns.

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <thread>
#include <vector>

#include "campaign_runs.h"
#include "wingman/config.h"
#include "wingman/mc/campaign.h"

namespace wingman::mc {
namespace {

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

}  // namespace
}  // namespace wingman::mc
