// wingman estimate (docs/ANALYSIS.md): subset simulation and crude sampling of an event whose
// probability is known exactly, determinism across thread counts, a SIGKILL mid-level and its
// resume, the campaign's estimate option and the gate.

#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <thread>

#include "campaign_runs.h"
#include "wingman/analysis/estimate.h"
#include "wingman/config.h"
#include "wingman/mc/design.h"

namespace wingman::analysis {
namespace {

using mc::kData;
using mc::Temp;

// tests/data/estimate-campaign.yaml: the run ends at its dispersed duration_s, one of 500
// equally likely steps 16.00 ... 25.98 s, so requirements[0] (end_time_s <= 25.97) is violated
// exactly when the draw is 25.98: P = 1/500 = 2e-3, whatever the other draws and disturbances.
constexpr double kExactP = 2e-3;

mc::CampaignSpec Campaign() { return mc::LoadCampaign(kData + "estimate-campaign.yaml"); }

EstimateOptions Options(const std::string& store, const std::string& method, long runs,
                        int threads) {
  EstimateOptions o;
  o.method = method;
  o.runs = runs;
  o.seed = 5;
  o.threads = threads;
  o.progress = false;
  o.store = store;
  return o;
}

TEST(Estimate, SubsetFindsAKnownProbabilityWithinItsInterval) {
  const mc::CampaignSpec c = Campaign();
  const std::string store = Temp("subset.db");
  const EstimateResult r = Estimate(c, c.requirements[0], Options(store, "subset", 500, 2));
  ASSERT_TRUE(r.reached);
  EXPECT_LE(r.lower95, kExactP);
  EXPECT_GE(r.upper95, kExactP);
  EXPECT_GT(r.cov, 0.05);
  EXPECT_LT(r.cov, 0.6);
  // 2e-3 is three levels of p0 = 0.1 below 1 at most: level 0, 1 and the last.
  ASSERT_GE(r.levels.size(), 3u);
  EXPECT_EQ(r.levels.back().threshold, 0.0);
  long runs = 0;
  for (std::size_t k = 0; k < r.levels.size(); ++k) {
    const EstimateLevel& l = r.levels[k];
    runs += l.runs;
    // p0 = 0.1, more with ties (the margin moves in 0.02 s steps of the run's end)
    if (k + 1 < r.levels.size()) {
      EXPECT_TRUE(l.conditional >= 0.1 && l.conditional < 0.5) << k;
    }
    if (k > 0) {
      EXPECT_GT(l.acceptance, 0.05) << k;  // the chains move
      EXPECT_LT(l.threshold, r.levels[k - 1].threshold) << k;
      EXPECT_LE(l.runs, 450) << k;  // the 50 seeds are not flown again
    }
  }
  EXPECT_EQ(runs, r.runs);
  // Every run the estimate counts is one row of its store: no state is evaluated twice.
  EXPECT_EQ(static_cast<long>(mc::Store::Open(store, true).Statuses().size()), r.runs);
  EXPECT_EQ(r.flown, r.runs);
}

TEST(Estimate, CrudeFindsTheSameProbabilityWithinClopperPearson) {
  const mc::CampaignSpec c = Campaign();
  const EstimateResult r =
      Estimate(c, c.requirements[0], Options(Temp("crude.db"), "crude", 3000, 2));
  EXPECT_EQ(r.runs, 3000);
  EXPECT_LE(r.lower95, kExactP);
  EXPECT_GE(r.upper95, kExactP);
  EXPECT_DOUBLE_EQ(r.probability, static_cast<double>(r.failures) / 3000.0);
}

TEST(Estimate, SameBitsAtOneAndTwoThreadsAndFromItsStore) {
  const mc::CampaignSpec c = Campaign();
  const std::string one = Temp("t1.db"), two = Temp("t2.db");
  const EstimateResult a = Estimate(c, c.requirements[0], Options(one, "subset", 200, 1));
  const EstimateResult b = Estimate(c, c.requirements[0], Options(two, "subset", 200, 2));
  ASSERT_EQ(a.levels.size(), b.levels.size());
  EXPECT_EQ(a.probability, b.probability);
  EXPECT_EQ(a.cov, b.cov);
  for (std::size_t k = 0; k < a.levels.size(); ++k) {
    EXPECT_EQ(a.levels[k].threshold, b.levels[k].threshold);
    EXPECT_EQ(a.levels[k].acceptance, b.levels[k].acceptance);
  }
  // Again on the same store: every run is read back, nothing flown, the same estimate.
  const EstimateResult again = Estimate(c, c.requirements[0], Options(two, "subset", 200, 2));
  EXPECT_EQ(again.flown, 0);
  EXPECT_EQ(again.reused, b.runs);
  EXPECT_EQ(again.probability, b.probability);
  // Another seed draws other points: the store refuses them.
  EstimateOptions other = Options(two, "subset", 200, 2);
  other.seed = 6;
  EXPECT_THROW((void)Estimate(c, c.requirements[0], other), mc::StoreError);
}

TEST(Estimate, KilledMidLevelAndResumedWritesTheSameResult) {
  const std::string camp = kData + "estimate-campaign.yaml";
  const std::string whole = mc::TestPath("whole"), killed = mc::TestPath("killed");
  std::filesystem::remove_all(whole);
  std::filesystem::remove_all(killed);
  const std::string args = " --requirement 0 --runs 1000 --seed 5 --threads 2 --quiet";
  ASSERT_EQ(mc::Cli("estimate " + camp + args + " --out " + whole + " >/dev/null"), 0);
  const pid_t pid = fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    execl(WINGMAN_BINARY, WINGMAN_BINARY, "estimate", camp.c_str(), "--requirement", "0", "--runs",
          "1000", "--seed", "5", "--threads", "2", "--quiet", "--out", killed.c_str(),
          static_cast<char*>(nullptr));
    _exit(127);
  }
  // Kill once level 1 has stored runs: level 0 holds 1000.
  const std::string store = killed + "/runs.db";
  std::size_t at_kill = 0;
  for (int i = 0; i < 2000 && at_kill <= 1000; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
    try {
      at_kill = mc::Store::Open(store, true).Statuses().size();
    } catch (const mc::StoreError&) {
    }
  }
  kill(pid, SIGKILL);
  int status = 0;
  waitpid(pid, &status, 0);
  ASSERT_TRUE(WIFSIGNALED(status)) << "the estimate ended before the kill";
  EXPECT_FALSE(std::filesystem::exists(killed + "/result.json"));
  const auto full = nlohmann::json::parse(mc::Slurp(whole + "/result.json"));
  EXPECT_GT(at_kill, 1000u);
  EXPECT_LT(static_cast<long>(at_kill), full["runs"].get<long>());  // killed mid-chain
  ASSERT_EQ(mc::Cli("estimate " + camp + args + " --out " + killed + " >/dev/null"), 0);
  EXPECT_EQ(mc::Slurp(killed + "/result.json"), mc::Slurp(whole + "/result.json"));
  EXPECT_GE(full["levels"].size(), 3u);
}

TEST(Estimate, BadInputIsRefusedWithThePlace) {
  const std::string camp = kData + "estimate-campaign.yaml", out = mc::TestPath("bad");
  std::filesystem::remove_all(out);
  const std::string err = Temp("bad.err");
  EXPECT_EQ(mc::Cli("estimate " + camp + " --requirement 9 --out " + out + " 2>" + err), 2);
  EXPECT_NE(mc::Slurp(err).find("--requirement: expected 0 to 2 ("), std::string::npos)
      << mc::Slurp(err);
  EXPECT_EQ(mc::Cli("estimate " + camp + " --event colision --out " + out + " 2>" + err), 2);
  EXPECT_NE(mc::Slurp(err).find("'colision' is not an event class"), std::string::npos);
  EXPECT_EQ(
      mc::Cli("estimate " + camp + " --event collision --runs 105 --out " + out + " 2>" + err), 2);
  EXPECT_NE(mc::Slurp(err).find("--runs: expected a multiple of 10"), std::string::npos);
  EXPECT_EQ(mc::Cli("estimate " + camp + " --out " + out + " 2>" + err), 2);
  EXPECT_NE(mc::Slurp(err).find("expected one of --event E or --requirement N"), std::string::npos);
  // A margin without a slope (failed: +1 or -1) is refused, not estimated wrongly.
  EXPECT_EQ(mc::Cli("estimate " + camp + " --event failed --runs 100 --out " + out + " 2>" + err),
            2);
  EXPECT_NE(mc::Slurp(err).find("continuous margin"), std::string::npos) << mc::Slurp(err);
  // The campaign option is checked at load, its line named.
  const std::string bad = Temp("bad-option.yaml");
  std::string text = mc::Slurp(camp);
  text.replace(text.find("runs_per_level: 100}"), 20, "runs_per_level: 105}");
  std::ofstream(bad) << text;
  std::filesystem::copy_file(kData + "mc-scenario.yaml", mc::TestDir() + "/mc-scenario.yaml",
                             std::filesystem::copy_options::overwrite_existing);
  try {
    (void)mc::LoadCampaign(bad);
    ADD_FAILURE() << "loaded";
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.key(), "requirements[1].estimate.runs_per_level");
    EXPECT_GT(e.line(), 0);
  }
  text = mc::Slurp(camp);
  text.replace(text.find("{metric: end_time_s, stat: max, max: 25.97}"), 43,
               "{metric: end_time_s, stat: max, max: 25.97, estimate: {method: crude}}");
  std::ofstream(bad) << text;
  try {
    (void)mc::LoadCampaign(bad);
    ADD_FAILURE() << "loaded";
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.key(), "requirements[0].estimate");
    EXPECT_NE(std::string(e.what()).find("probability requirement"), std::string::npos);
  }
}

TEST(Estimate, GateChecksTheRequirementsThatCarryTheOption) {
  const std::string camp = kData + "estimate-campaign.yaml", out = mc::TestPath("gate");
  std::filesystem::remove_all(out);
  const std::string txt = Temp("gate.txt");
  // requirements[1]: separation below 50 m, P upper 95 % <= 0.999 by subset; requirements[2]
  // the same below 1e-6 by crude sampling: one passes, one fails.
  EXPECT_EQ(mc::Cli("estimate " + camp + " --gate --threads 2 --quiet --out " + out + " >" + txt),
            1);
  const std::string text = mc::Slurp(txt);
  EXPECT_NE(text.find("2 requirements checked by estimate"), std::string::npos) << text;
  EXPECT_NE(text.find("by subset"), std::string::npos) << text;
  EXPECT_NE(text.find(": pass"), std::string::npos) << text;
  EXPECT_NE(text.find(": FAIL"), std::string::npos) << text;
  EXPECT_NE(text.find("gate: FAIL"), std::string::npos) << text;
  const auto j = nlohmann::json::parse(mc::Slurp(out + "/result.json"));
  ASSERT_EQ(j["gate"].size(), 2u);
  EXPECT_TRUE(j["gate"][0]["pass"].get<bool>());
  EXPECT_FALSE(j["gate"][1]["pass"].get<bool>());
  EXPECT_TRUE(std::filesystem::exists(out + "/requirement-1/result.json"));
  // mc --gate names them as estimate's, and its verdict leaves them out: requirements[2]
  // fails on mc's crude counts too, and mc passes (requirements[0] holds on its 100 runs).
  const std::string db = Temp("gate-mc.db");
  EXPECT_EQ(mc::Cli("mc " + camp + " --out " + db + " --quiet --gate >" + txt), 0);
  const std::string mc_text = mc::Slurp(txt);
  EXPECT_NE(mc_text.find("checked by `wingman estimate"), std::string::npos) << mc_text;
}

}  // namespace
}  // namespace wingman::analysis
