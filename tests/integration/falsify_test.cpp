// wingman falsify: the search finds failures, the same at any thread count and after a kill;
// its failures fly again from their scenario files; the log density of the draws; bad input.

#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <numbers>
#include <string>
#include <vector>

#include "campaign_runs.h"
#include "wingman/analysis/falsify.h"
#include "wingman/config.h"
#include "wingman/mc/design.h"
#include "wingman/sim.h"

namespace wingman::analysis {
namespace {

namespace fs = std::filesystem;
using mc::Slurp;
using mc::TestPath;

/// The test campaign with a third requirement that few of its runs violate: a least
/// separation of 17 m (the followers fly 50 m apart and close up to 19-28 m in the vic and the
/// turn; none of the campaign's 24 runs comes closer than 18.8 m).
std::string Campaign(const std::string& stem, int duration_s = 30) {
  const std::string dir = mc::TestDir();
  std::string scen = Slurp(mc::kData + "mc-scenario.yaml");
  scen.replace(scen.find("duration_s: 30"), 14, "duration_s: " + std::to_string(duration_s));
  std::ofstream(dir + "/" + stem + "-scenario.yaml") << scen;
  std::string body = Slurp(mc::kData + "mc-campaign.yaml");
  body.replace(body.find("scenario: mc-scenario.yaml"), 26, "scenario: " + stem + "-scenario.yaml");
  body.replace(body.find("statistics:"), 11,
               "  - {metric: min_separation_m, stat: p1, min: 17}\n"
               "  - {metric: \"time_to_formation_s[vic]\", stat: p95, max: 10}\n"
               "statistics:");
  const std::string camp = dir + "/" + stem + "-campaign.yaml";
  std::ofstream(camp) << body;
  return camp;
}

std::string Fresh(const std::string& name) {
  const std::string p = TestPath(name);
  fs::remove_all(p);
  return p;
}

FalsifyOptions Options(const std::string& out, long budget, int threads) {
  FalsifyOptions o;
  o.requirement = 3;
  o.budget = budget;
  o.seed = 11;
  o.threads = threads;
  o.progress = false;
  o.out_dir = out;
  return o;
}

TEST(Falsify, FindsDistinctLikelyFailuresTheSameAtOneAndTwoThreads) {
  const mc::CampaignSpec c = mc::LoadCampaign(Campaign("threads"));
  const std::string one = Fresh("one"), two = Fresh("two");
  const FalsifyResult a = Falsify(c, Options(one, 80, 1));
  const FalsifyResult b = Falsify(c, Options(two, 80, 2));
  EXPECT_EQ(a.evaluations, 80);
  ASSERT_GT(a.failures, 0) << "the search should find runs below 17 m";
  ASSERT_FALSE(a.top.empty());
  for (std::size_t i = 0; i < a.top.size(); ++i) {
    EXPECT_LE(a.top[i].margin, 0.0);
    if (i > 0) {
      EXPECT_GE(a.top[i - 1].log_density, a.top[i].log_density);
    }
    for (std::size_t j = 0; j < i; ++j) EXPECT_TRUE(Distinct(a.top[i], a.top[j]));
  }
  mc::ExpectSameRows(mc::Rows(one + "/runs.db"), mc::Rows(two + "/runs.db"));
  EXPECT_EQ(Slurp(one + "/result.json"), Slurp(two + "/result.json"));
  // The scenario files, but for their comment (which names the directory).
  auto scenario = [](const std::string& dir) {
    const std::string t = Slurp(dir + "/failure-1.yaml");
    return t.substr(t.find("\nname:"));
  };
  EXPECT_EQ(scenario(one), scenario(two));
  // The baseline: the campaign's own runs, as many as the budget (the campaign has 24).
  ASSERT_TRUE(a.has_baseline);
  EXPECT_EQ(a.baseline.runs, 24);
  EXPECT_EQ(a.baseline.failures, 0);
  EXPECT_EQ(mc::Rows(one + "/baseline.db").size(), static_cast<std::size_t>(a.baseline.runs));
}

// The cross-entropy method, the measured alternative: it finds the test campaign's rare
// failures too, the same at 1 and 2 threads.
TEST(Falsify, TheCrossEntropyMethodFindsThemTooTheSameAtAnyThreadCount) {
  const mc::CampaignSpec c = mc::LoadCampaign(Campaign("cem"));
  const std::string one = Fresh("one"), two = Fresh("two");
  FalsifyOptions o = Options(one, 150, 1);
  o.method = "cem";
  o.fly_baseline = false;
  const FalsifyResult a = Falsify(c, o);
  o.out_dir = two;
  o.threads = 2;
  (void)Falsify(c, o);
  EXPECT_GT(a.failures, 0);
  EXPECT_EQ(a.restarts.front().lambda, 50);
  mc::ExpectSameRows(mc::Rows(one + "/runs.db"), mc::Rows(two + "/runs.db"));
  EXPECT_EQ(Slurp(one + "/result.json"), Slurp(two + "/result.json"));
}

// A failure's scenario file is the run: simulated from the file, it gives the stored row
// exactly, and so does `wingman sim` of it for a store the program wrote; `wingman replay`
// re-flies the stored row bit for bit. (The test binary and the program can differ in the last
// bits of a run, so each store is compared with the process kind that wrote it.)
TEST(Falsify, AWrittenFailureFliesToTheStoredRunsMetrics) {
  const std::string camp = Campaign("sim");
  const mc::CampaignSpec c = mc::LoadCampaign(camp);
  const std::string out = Fresh("out"), cli = Fresh("cli");
  FalsifyOptions o = Options(out, 60, 2);
  o.fly_baseline = false;
  const FalsifyResult r = Falsify(c, o);
  ASSERT_FALSE(r.top.empty());
  const Failure& f = r.top.front();
  mc::RunRecord stored;
  ASSERT_TRUE(mc::Store::Open(out + "/runs.db", true).Read(f.run, &stored));
  const ScenarioSpec spec = LoadScenarioFile(f.scenario_file);
  EXPECT_EQ(spec.random_seed, c.seed);
  EXPECT_EQ(spec.random_run, static_cast<std::uint64_t>(f.run));
  const RunResult run = Simulate(spec, Prepare(spec), {});
  const mc::RunRecord again = mc::MakeRecord(f.run, spec, run, 0.0, stored.dispersed_json);
  std::string diff;
  EXPECT_TRUE(mc::SameBits(stored, again, &diff)) << diff;

  // Through the program: the same search, then sim --json prints the stored run's metrics.
  ASSERT_EQ(mc::Cli("falsify " + camp + " --out " + cli +
                    " --requirement 3 --runs 60 --seed 11 --threads 2 --quiet >/dev/null"),
            0);
  const nlohmann::json res = nlohmann::json::parse(Slurp(cli + "/result.json"));
  ASSERT_FALSE(res["top"].empty());
  const long k = res["top"][0]["run"].get<long>();
  EXPECT_EQ(k, f.run) << "the same search in both processes";
  ASSERT_TRUE(mc::Store::Open(cli + "/runs.db", true).Read(k, &stored));
  const std::string json = TestPath("sim.json");
  ASSERT_EQ(mc::Cli("sim " + cli + "/" + res["top"][0]["scenario"].get<std::string>() +
                    " --json >" + json),
            0);
  const nlohmann::json m = nlohmann::json::parse(Slurp(json))["metrics"];
  EXPECT_EQ(m["min_separation"]["min_m"].get<double>(),
            stored.metrics[mc::MetricIndex("min_separation_m")]);
  for (const char* key :
       {"rms_formation_error_m", "peak_bank_deg", "peak_load_factor", "saturation_fraction"}) {
    EXPECT_EQ(m[key].get<double>(), stored.metrics[mc::MetricIndex(key)]) << key;
  }
  EXPECT_EQ(mc::Cli("replay " + cli + "/runs.db --run " + std::to_string(k) + " >/dev/null"), 0);
}

TEST(Falsify, AKilledSearchResumesToTheSameResultAndRows) {
  const std::string camp = Campaign("kill", 120);
  const std::string whole = Fresh("whole"), killed = Fresh("killed");
  const std::string args = " --requirement 3 --runs 150 --seed 5 --threads 2 --quiet";
  const int rc = mc::Cli("falsify " + camp + " --out " + whole + args + " >/dev/null");
  ASSERT_LE(rc, 1);  // 0: a failure found, 1: none
  const pid_t pid = fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    execl(WINGMAN_BINARY, WINGMAN_BINARY, "falsify", camp.c_str(), "--out", killed.c_str(),
          "--requirement", "3", "--runs", "150", "--seed", "5", "--threads", "2", "--quiet",
          static_cast<char*>(nullptr));
    _exit(127);
  }
  mc::WaitForRows(killed + "/runs.db");  // a generation is stored: the kill lands mid-search
  kill(pid, SIGKILL);
  int status = 0;
  waitpid(pid, &status, 0);
  EXPECT_TRUE(WIFSIGNALED(status));
  EXPECT_FALSE(fs::exists(killed + "/result.json"));
  const long stored_at_kill = static_cast<long>(mc::Rows(killed + "/runs.db").size());
  EXPECT_LT(stored_at_kill, 150);
  ASSERT_EQ(mc::Cli("falsify " + camp + " --out " + killed + args + " >/dev/null"), rc);
  mc::ExpectSameRows(mc::Rows(whole + "/runs.db"), mc::Rows(killed + "/runs.db"));
  EXPECT_EQ(Slurp(whole + "/result.json"), Slurp(killed + "/result.json"));
}

TEST(Falsify, RefusesBadInputNamingThePlace) {
  const std::string camp = Campaign("bad");
  const std::string out = Fresh("out"), err = TestPath("err");
  auto run = [&](const std::string& args) {
    return mc::Cli("falsify " + camp + " --out " + out + " " + args + " --quiet >/dev/null 2>" +
                   err);
  };
  EXPECT_EQ(run("--requirement 5 --runs 10"), 2);
  EXPECT_NE(Slurp(err).find("--requirement: expected 1..4"), std::string::npos) << Slurp(err);
  EXPECT_NE(Slurp(err).find("1: collision probability_upper95 <= 0.5"), std::string::npos)
      << Slurp(err);
  EXPECT_EQ(run("--requirement 0 --runs 10"), 2);
  // A time to formation of one shape has no value per run: refused with its line.
  EXPECT_EQ(run("--requirement 4 --runs 10"), 2);
  EXPECT_NE(Slurp(err).find("has no value per run"), std::string::npos) << Slurp(err);
  EXPECT_NE(Slurp(err).find("-campaign.yaml:24"), std::string::npos) << Slurp(err);
  EXPECT_EQ(run("--requirement 1 --runs 10 --method annealing"), 2);
  EXPECT_NE(Slurp(err).find("--method: expected cmaes or cem, got 'annealing'"), std::string::npos)
      << Slurp(err);
  EXPECT_EQ(run("--requirement 1 --runs 0"), 2);
  EXPECT_NE(Slurp(err).find("--runs: expected a budget of at least 1"), std::string::npos);
  EXPECT_FALSE(fs::exists(out + "/runs.db")) << "nothing flies on bad input";
  // An --out holding another command's store (here a campaign's, from wingman mc).
  fs::create_directories(out);
  ASSERT_EQ(mc::Cli("mc " + camp + " --out " + out + "/runs.db --quiet >/dev/null"), 0);
  EXPECT_EQ(run("--requirement 1 --runs 10"), 2);
  EXPECT_NE(Slurp(err).find("holds other runs"), std::string::npos) << Slurp(err);
  // A --baseline store of another campaign.
  const std::string other = Fresh("other.db");
  ASSERT_EQ(mc::Cli("mc " + mc::kData + "mc-campaign.yaml --out " + other + " --quiet >/dev/null"),
            0);
  const std::string out2 = Fresh("out2");
  EXPECT_EQ(mc::Cli("falsify " + camp + " --out " + out2 + " --requirement 1 --runs 5 --baseline " +
                    other + " --quiet >/dev/null 2>" + err),
            2);
  EXPECT_NE(Slurp(err).find("--baseline: " + other + " holds the runs of another campaign"),
            std::string::npos)
      << Slurp(err);
}

// Random sampling read from the campaign's own store: its runs, failures and interval.
TEST(Falsify, ReadsRandomSamplingFromACampaignStore) {
  const std::string camp = Campaign("base");
  const mc::CampaignSpec c = mc::LoadCampaign(camp);
  const std::string store = Fresh("campaign.db"), out = Fresh("out");
  ASSERT_EQ(mc::Cli("mc " + camp + " --out " + store + " --quiet >/dev/null"), 0);
  FalsifyOptions o = Options(out, 10, 2);
  o.baseline_store = store;
  const FalsifyResult r = Falsify(c, o);
  ASSERT_TRUE(r.has_baseline);
  EXPECT_EQ(r.baseline.runs, 24);
  const mc::Requirement q = FalsifyRequirement(c, 3);
  long k = 0, first = 0;
  for (const mc::RunRecord& row : mc::Rows(store)) {
    const bool v = mc::Violates(q, mc::SampleRun(c, mc::MakeLatinHypercube(c), 0).scenario, row);
    if (v && k++ == 0) first = row.run_id + 1;
  }
  EXPECT_EQ(r.baseline.failures, k);
  EXPECT_EQ(r.baseline.first_failure, first);
  EXPECT_LE(r.baseline.p_lower, r.baseline.p);
  EXPECT_GE(r.baseline.p_upper, r.baseline.p);
}

TEST(LogDensity, MatchesTheClosedFormsAndIntegratesToOne) {
  mc::Dispersion d;
  d.p1 = {1.0};
  d.p2 = {4.0};
  d.lo = {0.0};
  d.hi = {2.0};
  d.dist = mc::Distribution::kUniform;
  EXPECT_DOUBLE_EQ(mc::LogDensity(d, 0, 2.0), -std::log(3.0));
  d.dist = mc::Distribution::kNormal;
  EXPECT_DOUBLE_EQ(mc::LogDensity(d, 0, 3.0),
                   -0.5 * 0.25 - std::log(4.0) - 0.5 * std::log(2 * std::numbers::pi));
  d.dist = mc::Distribution::kUniformInt;
  EXPECT_DOUBLE_EQ(mc::LogDensity(d, 0, 2.0), -std::log(4.0));
  d.dist = mc::Distribution::kChoice;
  d.choices = {"a", "b", "c"};
  EXPECT_DOUBLE_EQ(mc::LogDensity(d, 0, 0.0), -std::log(3.0));
  // Densities over their support integrate to 1 (midpoint rule).
  auto integral = [&](double a, double b) {
    const int n = 20000;
    double s = 0;
    for (int k = 0; k < n; ++k) {
      s += std::exp(mc::LogDensity(d, 0, a + (b - a) * (k + 0.5) / n)) * (b - a) / n;
    }
    return s;
  };
  d.dist = mc::Distribution::kLogUniform;
  EXPECT_NEAR(integral(1.0, 4.0), 1.0, 1e-6);
  d.dist = mc::Distribution::kTruncatedNormal;
  EXPECT_NEAR(integral(0.0, 2.0), 1.0, 1e-6);
}

TEST(LogDensity, OfAPointIsTheSumOverItsDraws) {
  const mc::CampaignSpec c = mc::LoadCampaign(mc::kData + "mc-campaign.yaml");
  const mc::UnitCube cube = mc::UnitCubeOf(c);
  std::vector<double> u(static_cast<std::size_t>(cube.dims), 0.5);
  u[6] = 0.9;  // the manoeuvre generator's count: 1 (of 0..1)
  const nlohmann::json drawn =
      nlohmann::json::parse(mc::SampleRun(c, mc::MakeLatinHypercube(c), 0, {}, u).dispersed_json);
  double want = 0;
  for (const mc::Dispersion& d : c.dispersions) {
    want += mc::LogDensity(d, 0, drawn[d.path].is_number() ? drawn[d.path].get<double>() : 0.0);
  }
  want += -std::log(2.0) - std::log(25.0 - 18.0) - std::log(40.0);  // count, time, heading
  EXPECT_NEAR(mc::DrawLogDensity(c, u), want, 1e-12);
  u[6] = 0.1;  // no manoeuvre: its entry's coordinates are unused
  EXPECT_NEAR(mc::DrawLogDensity(c, u), want + std::log(7.0) + std::log(40.0), 1e-12);
  EXPECT_THROW((void)mc::DrawLogDensity(c, std::vector<double>{0.5}), std::invalid_argument);
}

TEST(ScenarioRandomKey, SetsTheDisturbanceStreamsKey) {
  const std::string base = Slurp(mc::kData + "mc-scenario.yaml");
  const ScenarioSpec s = ParseScenario(base + "random: {seed: 4001, run: 17}\n", "s.yaml");
  EXPECT_EQ(s.random_seed, 4001u);
  EXPECT_EQ(s.random_run, 17u);
  try {
    (void)ParseScenario(base + "random: {seed: -3}\n", "s.yaml");
    FAIL() << "a negative seed is refused";
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.key(), "random.seed");
    EXPECT_NE(std::string(e.what()).find("expected an integer in [0, 18446744073709551615]"),
              std::string::npos);
  }
}

}  // namespace
}  // namespace wingman::analysis
