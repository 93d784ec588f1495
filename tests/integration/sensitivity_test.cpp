// wingman sensitivity: the Saltelli design and OpenTURNS' estimators on the Ishigami function
// (the command's code path with the function in place of the flight), then a small campaign
// flown end to end: structural facts, determinism across threads, resume after SIGKILL.

#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>
#include <openturns/JansenSensitivityAlgorithm.hxx>
#include <openturns/Sample.hxx>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <numbers>
#include <string>
#include <vector>

#include "campaign_runs.h"
#include "wingman/analysis/sensitivity.h"
#include "wingman/random.h"

namespace wingman::analysis {
namespace {

namespace fs = std::filesystem;

// Ishigami & Homma 1990; the indices for a = 7, b = 0.1 (docs/ANCHORS, Saltelli et al. 2008).
constexpr double kA = 7.0, kB = 0.1;
constexpr double kS1[] = {0.3139, 0.4424, 0.0}, kST[] = {0.5576, 0.4424, 0.2437};
constexpr double kVariance = 13.8446;

double Ishigami(const std::vector<double>& u) {
  const double pi = std::numbers::pi;
  const double x1 = -pi + 2 * pi * u[0], x2 = -pi + 2 * pi * u[1], x3 = -pi + 2 * pi * u[2];
  return std::sin(x1) + kA * std::sin(x2) * std::sin(x2) + kB * std::pow(x3, 4) * std::sin(x1);
}

std::vector<SobolInput> ThreeInputs() { return {{"x1", 0, 1}, {"x2", 1, 1}, {"x3", 2, 1}}; }

std::vector<std::string> Names(const SaltelliDesign& d) {
  std::vector<std::string> n;
  for (const SobolInput& i : d.inputs) n.push_back(i.name);
  return n;
}

// The design's AB_i is A with input i's coordinates from B, and keeps A's disturbance run but
// for the disturbances, which take B's.
TEST(SaltelliDesign, MixesOneInputFromBAndKeysTheDisturbancesByRunId) {
  std::vector<SobolInput> in = {{"g", 0, 2}, {"h", 2, 1}, {"disturbances", 0, 0, true}};
  const SaltelliDesign d = MakeSaltelliDesign(5, 3, in, 3);
  EXPECT_EQ(d.Runs(), 5 * 5);
  const std::vector<double> m = d.Mixed(0, 4);
  EXPECT_EQ(m[0], d.b[4][0]);
  EXPECT_EQ(m[1], d.b[4][1]);
  EXPECT_EQ(m[2], d.a[4][2]);
  EXPECT_NE(d.a[4][0], d.b[4][0]);
  EXPECT_EQ(d.Mixed(2, 1), d.a[1]);
  EXPECT_EQ(d.MixedRun(0, 3), 3);
  EXPECT_EQ(d.MixedRun(2, 3), 5 + 3);
  // The points are the seed's alone.
  EXPECT_EQ(MakeSaltelliDesign(5, 3, in, 3).a, d.a);
  EXPECT_NE(MakeSaltelliDesign(5, 3, in, 4).a, d.a);
  EXPECT_THROW((void)MakeSaltelliDesign(1, 3, in, 3), std::invalid_argument);
  in[1].size = 2;
  EXPECT_THROW((void)MakeSaltelliDesign(5, 3, in, 3), std::invalid_argument);
}

// The chosen estimators (Mauntz-Kucherenko first order, Jansen total order) hold Ishigami's
// six indices within their asymptotic 95 % intervals on this design; every estimator is within
// 0.05. A 95 % interval misses now and then: the design of seed 1 misses x3's ST (0.2307,
// upper 0.2397, the x3^4 term's heavy tail), and ComparedOnIshigamiOverIndependentDesigns
// measures how often (91-97 %).
TEST(SobolEstimator, RecoversTheIshigamiIndicesWithinItsIntervals) {
  const SaltelliDesign d = MakeSaltelliDesign(10000, 3, ThreeInputs(), 2);
  const std::vector<double> y =
      EvaluateDesign(d, [](const std::vector<double>& u, long) { return Ishigami(u); });
  const SobolEstimate e = EstimateSobol(y, d.n, Names(d), {});
  EXPECT_NEAR(e.variance, kVariance, 0.3);
  ASSERT_EQ(e.indices.size(), 3u);
  for (int k = 0; k < 3; ++k) {
    const SobolIndex& x = e.indices[static_cast<std::size_t>(k)];
    EXPECT_LE(x.first_lower, kS1[k]) << x.input << " S1 " << x.first;
    EXPECT_GE(x.first_upper, kS1[k]) << x.input << " S1 " << x.first;
    EXPECT_LE(x.total_lower, kST[k]) << x.input << " ST " << x.total;
    EXPECT_GE(x.total_upper, kST[k]) << x.input << " ST " << x.total;
    EXPECT_LT(x.first_upper - x.first_lower, 0.1);  // an interval that says something
    EXPECT_LT(x.total_upper - x.total_lower, 0.1);
    for (const std::vector<SobolIndex>& by : e.by_estimator) {
      EXPECT_NEAR(by[static_cast<std::size_t>(k)].first, kS1[k], 0.05);
      EXPECT_NEAR(by[static_cast<std::size_t>(k)].total, kST[k], 0.05);
    }
  }
}

// Bootstrap intervals (OpenTURNS' generator seeded from the options): the same bits for the
// same seed, about as wide as the asymptotic ones, around the estimate.
TEST(SobolEstimator, BootstrapIntervalsAreSeededAndAgreeWithTheAsymptoticOnes) {
  const SaltelliDesign d = MakeSaltelliDesign(2000, 3, ThreeInputs(), 4);
  const std::vector<double> y =
      EvaluateDesign(d, [](const std::vector<double>& u, long) { return Ishigami(u); });
  SobolOptions boot;
  boot.bootstrap = 100;
  const SobolEstimate a = EstimateSobol(y, d.n, Names(d), {});
  const SobolEstimate b1 = EstimateSobol(y, d.n, Names(d), boot);
  const SobolEstimate b2 = EstimateSobol(y, d.n, Names(d), boot);
  boot.seed = 2;
  const SobolEstimate b3 = EstimateSobol(y, d.n, Names(d), boot);
  for (std::size_t k = 0; k < 3; ++k) {
    const SobolIndex &x = b1.indices[k], &z = a.indices[k];
    EXPECT_EQ(x.first, z.first);
    EXPECT_EQ(x.first_lower, b2.indices[k].first_lower);
    EXPECT_EQ(x.total_upper, b2.indices[k].total_upper);
    EXPECT_NE(x.total_upper, b3.indices[k].total_upper);
    const double wb = x.total_upper - x.total_lower, wa = z.total_upper - z.total_lower;
    EXPECT_GT(wb, wa / 2) << x.input;
    EXPECT_LT(wb, wa * 2) << x.input;
    EXPECT_LT(x.first_lower, x.first_upper);
  }
}

// The disturbances as an input: Ishigami plus noise drawn from the row's disturbance run. The
// noise's share of the variance is its index, first and total; the others scale by it.
TEST(SobolEstimator, TheDisturbancesAreAnInputLikeTheOthers) {
  std::vector<SobolInput> in = ThreeInputs();
  in.push_back({"disturbances", 0, 0, true});
  const SaltelliDesign d = MakeSaltelliDesign(20000, 3, in, 2);
  constexpr double kSd = 2.0;
  const std::vector<double> y = EvaluateDesign(d, [](const std::vector<double>& u, long run) {
    RandomStream r(11, static_cast<std::uint64_t>(run), 0);
    return Ishigami(u) + kSd * r.Normal();
  });
  const SobolEstimate e = EstimateSobol(y, d.n, Names(d), {});
  const double share = kVariance / (kVariance + kSd * kSd);
  for (int k = 0; k < 3; ++k) {
    const SobolIndex& x = e.indices[static_cast<std::size_t>(k)];
    EXPECT_LE(x.first_lower, kS1[k] * share) << x.input;
    EXPECT_GE(x.first_upper, kS1[k] * share) << x.input;
    EXPECT_LE(x.total_lower, kST[k] * share) << x.input;
    EXPECT_GE(x.total_upper, kST[k] * share) << x.input;
  }
  const SobolIndex& n = e.indices[3];
  EXPECT_LE(n.first_lower, 1 - share);
  EXPECT_GE(n.first_upper, 1 - share);
  EXPECT_LE(n.total_lower, 1 - share);
  EXPECT_GE(n.total_upper, 1 - share);
}

// OpenTURNS' estimators read the outputs only: the real input design and a placeholder of its
// size give the same bits.
TEST(SobolEstimator, TheInputDesignMattersOnlyByItsShape) {
  const SaltelliDesign d = MakeSaltelliDesign(500, 3, ThreeInputs(), 5);
  const std::vector<double> y =
      EvaluateDesign(d, [](const std::vector<double>& u, long) { return Ishigami(u); });
  OT::Sample real(0, 3), zeros(y.size(), 3), out(y.size(), 1);
  auto add = [&](const std::vector<double>& p) { real.add(OT::Point(p.begin(), p.end())); };
  for (const auto& p : d.a) add(p);
  for (const auto& p : d.b) add(p);
  for (std::size_t i = 0; i < 3; ++i) {
    for (long j = 0; j < d.n; ++j) add(d.Mixed(i, j));
  }
  for (std::size_t k = 0; k < y.size(); ++k) out(k, 0) = y[k];
  OT::JansenSensitivityAlgorithm with(real, out, 500), without(zeros, out, 500);
  with.setUseAsymptoticDistribution(true);
  without.setUseAsymptoticDistribution(true);
  EXPECT_EQ(with.getFirstOrderIndices(), without.getFirstOrderIndices());
  EXPECT_EQ(with.getTotalOrderIndices(), without.getTotalOrderIndices());
  EXPECT_EQ(with.getTotalOrderIndicesInterval().getUpperBound(),
            without.getTotalOrderIndicesInterval().getUpperBound());
  const SobolEstimate e = EstimateSobol(y, d.n, Names(d), {SobolEstimator::kJansen});
  EXPECT_EQ(e.indices[1].first, with.getFirstOrderIndices()[1]);
  // A row missing or not finite is refused, never dropped.
  std::vector<double> bad = y;
  bad[7] = std::nan("");
  EXPECT_THROW((void)EstimateSobol(bad, d.n, Names(d), {}), std::invalid_argument);
  bad.pop_back();
  EXPECT_THROW((void)EstimateSobol(bad, d.n, Names(d), {}), std::invalid_argument);
}

// The measurement behind the defaults (docs/ANALYSIS.md, "Choosing the estimators"): each
// estimator's root-mean-square error over 60 independent designs of N = 1000 on Ishigami, and
// on Ishigami among 8 inputs of which 5 are inert (as most of a campaign's inputs are to its
// least separation), and how often its asymptotic 95 % interval holds the true index. The
// chosen pair is within 10 % of the best RMSE on each order and case and covers >= 85 %.
TEST(SobolEstimator, ComparedOnIshigamiOverIndependentDesigns) {
  constexpr int kDesigns = 60;
  constexpr long kN = 1000;
  const auto first = static_cast<std::size_t>(SobolOptions{}.first);
  const auto total = static_cast<std::size_t>(SobolOptions{}.total);
  for (const int dims : {3, 8}) {
    std::vector<SobolInput> in;
    for (int k = 0; k < dims; ++k) in.push_back({"x" + std::to_string(k + 1), k, 1});
    double sq1[4] = {}, sqt[4] = {};
    int cover1[4] = {}, covert[4] = {};
    const int cases = kDesigns * dims;
    for (int r = 0; r < kDesigns; ++r) {
      const SaltelliDesign d =
          MakeSaltelliDesign(kN, dims, in, 1000 + static_cast<std::uint64_t>(r));
      const std::vector<double> y =
          EvaluateDesign(d, [](const std::vector<double>& u, long) { return Ishigami(u); });
      const SobolEstimate e = EstimateSobol(y, d.n, Names(d), {});
      for (std::size_t m = 0; m < 4; ++m) {
        for (int k = 0; k < dims; ++k) {
          const double s1 = k < 3 ? kS1[k] : 0.0, st = k < 3 ? kST[k] : 0.0;
          const SobolIndex& x = e.by_estimator[m][static_cast<std::size_t>(k)];
          sq1[m] += (x.first - s1) * (x.first - s1);
          sqt[m] += (x.total - st) * (x.total - st);
          cover1[m] += x.first_lower <= s1 && s1 <= x.first_upper;
          covert[m] += x.total_lower <= st && st <= x.total_upper;
        }
      }
    }
    double best1 = 1e9, bestt = 1e9, rmse1[4], rmset[4];
    for (int m = 0; m < 4; ++m) {
      rmse1[m] = std::sqrt(sq1[m] / cases);
      rmset[m] = std::sqrt(sqt[m] / cases);
      best1 = std::min(best1, rmse1[m]);
      bestt = std::min(bestt, rmset[m]);
      std::printf("%d inputs %-18s S1 rmse %.4f covered %3d%%   ST rmse %.4f covered %3d%%\n", dims,
                  EstimatorName(static_cast<SobolEstimator>(m)), rmse1[m], cover1[m] * 100 / cases,
                  rmset[m], covert[m] * 100 / cases);
    }
    EXPECT_LE(rmse1[first], 1.1 * best1) << dims;
    EXPECT_LE(rmset[total], 1.1 * bestt) << dims;
    EXPECT_GE(cover1[first], 85 * cases / 100) << dims;
    EXPECT_GE(covert[total], 85 * cases / 100) << dims;
  }
}

/// The test campaign with one more dispersion the flight cannot depend on: the campaign's
/// statistics.separation_threshold_m replaces metrics.separation_distance_m in every run.
std::string CampaignWithAnInertInput() {
  const std::string dir = mc::TestDir();
  std::ofstream(dir + "/sens-scenario.yaml") << mc::Slurp(mc::kData + "mc-scenario.yaml");
  std::string body = mc::Slurp(mc::kData + "mc-campaign.yaml");
  body.replace(body.find("scenario: mc-scenario.yaml"), 26, "scenario: sens-scenario.yaml");
  const std::string anchor = "dispersions:\n";
  body.insert(body.find(anchor) + anchor.size(),
              "  - {path: \"metrics.separation_distance_m\", dist: uniform, min: 10, max: 20}\n");
  const std::string camp = dir + "/sens-campaign.yaml";
  std::ofstream(camp) << body;
  return camp;
}

nlohmann::json ResultOf(const std::string& dir) {
  return nlohmann::json::parse(mc::Slurp(dir + "/result.json"));
}

std::string Fresh(const std::string& name) {
  const std::string d = mc::TestPath(name);
  fs::remove_all(d);
  return d;
}

// GIVEN the test campaign and an input it cannot depend on WHEN its least separation's indices
// are estimated at 1 thread, and at 2 threads killed (SIGKILL) mid-design and resumed THEN both
// give the same result.json, the inert input's indices are 0, and ST >= S1 within the intervals.
TEST(Sensitivity, FliesACampaignDeterministicallyAndResumesAfterAKill) {
  const std::string camp = CampaignWithAnInertInput();
  const std::string whole = Fresh("whole"), killed = Fresh("killed");
  const std::string args = " --metric min_separation_m --runs 24 --seed 3 --quiet";
  ASSERT_EQ(mc::Cli("sensitivity " + camp + args + " --threads 1 --out " + whole + " >/dev/null"),
            0);
  const pid_t pid = fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    execl(WINGMAN_BINARY, WINGMAN_BINARY, "sensitivity", camp.c_str(), "--metric",
          "min_separation_m", "--runs", "24", "--seed", "3", "--quiet", "--threads", "2", "--out",
          killed.c_str(), static_cast<char*>(nullptr));
    _exit(127);
  }
  mc::WaitForRows(killed + "/ab-2.db");  // A, B and AB_1 are stored: the kill lands mid-design
  kill(pid, SIGKILL);
  int status = 0;
  waitpid(pid, &status, 0);
  EXPECT_TRUE(WIFSIGNALED(status));
  EXPECT_FALSE(fs::exists(killed + "/result.json"));  // it really was interrupted
  const std::string err = killed + "/resume.err";
  ASSERT_EQ(mc::Cli("sensitivity " + camp +
                    " --metric min_separation_m --runs 24 --seed 3 "
                    "--threads 2 --out " +
                    killed + " >/dev/null 2>" + err),
            0);
  EXPECT_NE(mc::Slurp(err).find("read back"), std::string::npos) << mc::Slurp(err);
  const nlohmann::json a = ResultOf(whole), b = ResultOf(killed);
  EXPECT_EQ(a.dump(), b.dump());

  // 7 dispersions, the manoeuvre generator, the disturbances; N (d + 2) runs.
  ASSERT_EQ(a["inputs"].size(), 9u);
  EXPECT_EQ(a["runs"], 24 * 11);
  EXPECT_EQ(a["inputs"][0]["input"], "metrics.separation_distance_m");
  EXPECT_EQ(a["inputs"][8]["input"], "disturbances");
  const nlohmann::json& inert = a["inputs"][0];
  EXPECT_EQ(inert["total"].get<double>(), 0.0);  // f(AB_i) = f(A) bit for bit
  EXPECT_LE(inert["first_lower"].get<double>(), 0.0);
  EXPECT_GE(inert["first_upper"].get<double>(), 0.0);
  EXPECT_LT(std::abs(inert["first"].get<double>()), 1e-12);
  double most = 0;
  for (const nlohmann::json& x : a["inputs"]) {
    const double s1 = x["first"], st = x["total"];
    const double half = (x["first_upper"].get<double>() - x["first_lower"].get<double>()) / 2 +
                        (x["total_upper"].get<double>() - x["total_lower"].get<double>()) / 2;
    EXPECT_GE(st, s1 - half) << x["input"];
    most = std::max(most, st);
  }
  EXPECT_GT(most, 0.05);  // something drives the least separation
  EXPECT_GT(a["variance"].get<double>(), 0.0);
  // The rows replay bit for bit at their point and disturbance run.
  EXPECT_EQ(mc::Cli("replay " + whole + "/ab-9.db --run 30 >/dev/null"), 0);
  EXPECT_EQ(mc::Cli("replay " + whole + "/ab-3.db --run 5 >/dev/null"), 0);
  // Another metric on the same directory flies nothing again.
  const std::string again = whole + "/again.err";
  ASSERT_EQ(mc::Cli("sensitivity " + camp + " --requirement 1 --runs 24 --seed 3 --out " + whole +
                    " >/dev/null 2>" + again),
            0);
  EXPECT_NE(mc::Slurp(again).find("0 runs flown"), std::string::npos) << mc::Slurp(again);
  EXPECT_EQ(ResultOf(whole)["output"]["kind"], "margin");
}

// Bad options are refused with the option named (exit 2), before anything flies.
TEST(Sensitivity, RefusesBadOptionsNamingThem) {
  const std::string out = Fresh("bad"), err = out + ".err";
  const std::string camp = mc::kData + "mc-campaign.yaml";
  auto run = [&](const std::string& args) {
    return mc::Cli("sensitivity " + camp + " --out " + out + " --runs 8 " + args + " 2>" + err);
  };
  EXPECT_EQ(run("--metric min_sep"), 2);
  EXPECT_NE(mc::Slurp(err).find("--metric: expected a metric column"), std::string::npos);
  EXPECT_EQ(run("--requirement 3"), 2);
  EXPECT_NE(mc::Slurp(err).find("has 2 requirements"), std::string::npos) << mc::Slurp(err);
  EXPECT_EQ(run("--requirement colision"), 2);
  EXPECT_NE(mc::Slurp(err).find("--requirement: expected"), std::string::npos);
  EXPECT_EQ(run(""), 2);
  EXPECT_NE(mc::Slurp(err).find("give one of --metric"), std::string::npos);
  EXPECT_EQ(run("--metric min_separation_m --requirement 1"), 2);
  EXPECT_EQ(mc::Cli("sensitivity " + camp + " --out " + out +
                    " --runs 1 --metric min_separation_m 2>/dev/null"),
            2);
  EXPECT_FALSE(fs::exists(out + "/runs.db"));
  // Runs that fail have no output: the design is refused whole, with the count and the first
  // (run 1 fails in A and in the 7 AB_i that keep its disturbance run id).
  const std::string failing = mc::TestDir() + "/sens-failing.yaml";
  std::string body = mc::Slurp(camp);
  body.replace(body.find("scenario: mc-scenario.yaml"), 26,
               "scenario: " + mc::kData + "mc-scenario.yaml");
  std::ofstream(failing) << body << "test_faults: {throw: [1]}\n";
  EXPECT_EQ(mc::Cli("sensitivity " + failing + " --out " + out +
                    " --runs 4 --metric min_separation_m --quiet 2>" + err),
            2);
  EXPECT_NE(mc::Slurp(err).find("is undefined for 8 of 40 runs of the design (8 status error; "
                                "the first: runs.db run 1"),
            std::string::npos)
      << mc::Slurp(err);
  EXPECT_FALSE(fs::exists(out + "/result.json"));
}

}  // namespace
}  // namespace wingman::analysis
