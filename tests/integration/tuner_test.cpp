// The gain tuner: job files, residuals, batch evaluation, NLopt and Ceres optimisation.

#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <set>
#include <string>
#include <thread>

#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include "wingman/config.h"
#include "wingman/simd.h"
#include "wingman/tune/tuner.h"

namespace wingman::tune {
namespace {

/// The same tuning history, evaluation by evaluation, every figure bit for bit (NaN as NaN);
/// not the wall times, nor whether an entry was read back from a journal.
void ExpectSameHistory(const TuneResult& a, const TuneResult& b) {
  auto same = [](double x, double y) {
    return std::memcmp(&x, &y, sizeof x) == 0 || (std::isnan(x) && std::isnan(y));
  };
  ASSERT_EQ(a.history.size(), b.history.size());
  for (std::size_t i = 0; i < a.history.size(); ++i) {
    SCOPED_TRACE("evaluation " + std::to_string(i + 1));
    const HistoryEntry &x = a.history[i], &y = b.history[i];
    EXPECT_EQ(x.evaluation, y.evaluation);
    EXPECT_EQ(x.values, y.values);
    EXPECT_TRUE(same(x.objective, y.objective)) << x.objective << " vs " << y.objective;
    EXPECT_TRUE(same(x.safety, y.safety));
    EXPECT_TRUE(same(x.performance, y.performance));
    EXPECT_EQ(x.runs, y.runs);
    EXPECT_EQ(x.feasible, y.feasible);
    ASSERT_EQ(x.constraints.size(), y.constraints.size());
    for (std::size_t k = 0; k < x.constraints.size(); ++k) {
      EXPECT_TRUE(same(x.constraints[k].value, y.constraints[k].value));
      EXPECT_TRUE(same(x.constraints[k].violation, y.constraints[k].violation));
      EXPECT_EQ(x.constraints[k].verdict, y.constraints[k].verdict);
    }
  }
}

std::string Data(const std::string& f) {
  return std::string(WINGMAN_SOURCE_DIR) + "/tests/data/" + f;
}

/// Writes a job next to the test campaign with `body` after the campaign line.
std::string WriteJob(const std::string& name, const std::string& body) {
  const std::string path =
      std::filesystem::path(::testing::TempDir()) / ("wingman-tune-" + name + ".yaml");
  std::ofstream(path) << "campaign: " << Data("mc-campaign.yaml") << "\n" << body;
  return path;
}

std::string LoadError(const std::string& body) {
  try {
    (void)LoadTuningJob(WriteJob("bad", body));
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "";
}

TEST(TuningJob, ReadsTheTestJob) {
  const TuningJob j = LoadTuningJob(Data("tune-job.yaml"));
  EXPECT_EQ(j.name, "tune-test");
  EXPECT_EQ(j.training_runs, 6);
  EXPECT_EQ(j.validation_runs, 6);
  ASSERT_EQ(j.parameters.size(), 2u);
  EXPECT_EQ(j.parameters[0].path, "apf.control.lateral.kp");
  EXPECT_EQ(j.parameters[0].initial, 0.5);
  EXPECT_EQ(j.parameters[1].scale, Scale::kLog);
  EXPECT_DOUBLE_EQ(j.parameters[1].initial, 20000.0);  // geometric mean of the bounds
  EXPECT_EQ(j.optimizer.method, Method::kBobyqa);
  EXPECT_EQ(j.optimizer.max_evaluations, 30);
  EXPECT_EQ(j.objective.not_reached_s, 30);
}

TEST(TuningJob, BadInputNamesFileKeyAndWhatWasExpected) {
  const std::string ok = "training_runs: 4\nvalidation_runs: 4\n";
  const std::string one = "parameters:\n  - {path: apf.k_a, min: 0.5, max: 2}\n";
  EXPECT_NE(LoadError(ok + "parameters:\n  - {path: apf.k_aa, min: 0.5, max: 2}\n")
                .find("parameters[0].path"),
            std::string::npos);
  EXPECT_NE(LoadError(ok + "parameters:\n  - {path: apf.k_a, min: 2, max: 1}\n")
                .find("expected a number above min"),
            std::string::npos);
  EXPECT_NE(LoadError(ok + "parameters:\n  - {path: apf.k_a, min: 0, max: 1, scale: log}\n")
                .find("positive number for a log scale"),
            std::string::npos);
  EXPECT_NE(LoadError(ok + "parameters:\n  - {path: apf.k_a, min: 0.5, max: 2, initial: 3}\n")
                .find("parameters[0].initial"),
            std::string::npos);
  EXPECT_NE(LoadError("training_runs: 20\nvalidation_runs: 5\n" + one).find("exceed the 24 runs"),
            std::string::npos);
  EXPECT_NE(LoadError(ok + one + "optimizer: {method: simplex}\n").find("optimizer.method"),
            std::string::npos);
  EXPECT_NE(LoadError(ok + one + "objective: {separation: {below: 3}}\n")
                .find("objective.separation.below"),
            std::string::npos);
  EXPECT_NE(LoadError(ok + one + one.substr(12)).find("already tuned"), std::string::npos);
  EXPECT_NE(LoadError(one).find("training_runs"), std::string::npos);
  EXPECT_NE(LoadError(ok + "parameters:\n  - {path: \"schedule[0].time_s\", min: 3, max: 8}\n"
                           "  - {path: \"schedule[00].time_s\", min: 3, max: 8}\n")
                .find("already tuned"),
            std::string::npos);
  const std::string e = LoadError(ok + "parameters:\n  - {path: apf.k_a, min: -1, max: 2}\n");
  EXPECT_NE(e.find("wingman-tune-bad.yaml"), std::string::npos) << e;
  EXPECT_NE(e.find("makes run 0's scenario invalid"), std::string::npos) << e;
}

TEST(TuningJob, NormalisedCoordinatesRoundTripAndLogIsGeometric) {
  const Parameter lin{"a", 2, 6, 3, Scale::kLinear, ""};
  const Parameter lg{"b", 10, 1000, 100, Scale::kLog, ""};
  EXPECT_DOUBLE_EQ(ToUnit(lin, 3), 0.25);
  EXPECT_DOUBLE_EQ(FromUnit(lin, 0.25), 3);
  EXPECT_DOUBLE_EQ(ToUnit(lg, 100), 0.5);
  EXPECT_NEAR(FromUnit(lg, 0.5), 100, 1e-12);
  EXPECT_EQ(FromUnit(lg, 1.0), 1000);  // clamped to the bound despite rounding
  EXPECT_EQ(FromUnit(lin, 1.5), 6);
}

TEST(Residuals, FollowTheObjectiveTerms) {
  ObjectiveSpec o;
  o.separation_below_m = 15;
  o.separation_weight = 2;
  o.no_fly_below_m = 100;
  o.no_fly_weight = 0.5;
  o.formation_error_weight = 0.1;
  o.time_weight = 0.05;
  o.not_reached_s = 200;
  mc::RunRecord r;
  r.status = "ok";
  r.metrics.fill(std::nan(""));
  auto set = [&](const char* name, double v) {
    for (std::size_t i = 0; i < mc::kMetricColumns.size(); ++i) {
      if (std::string(mc::kMetricColumns[i]) == name) r.metrics[i] = v;
    }
  };
  set("min_separation_m", 12);
  set("no_fly_min_clearance_m", -20);  // 20 m inside
  set("rms_formation_error_m", 30);
  set("formations_commanded", 2);
  set("formations_reached", 1);
  set("time_to_formation_mean_s", 40);
  const auto x = Residuals(o, r);
  EXPECT_DOUBLE_EQ(x[0], 2 * 3.0);
  EXPECT_DOUBLE_EQ(x[1], 0.5 * 120.0);
  EXPECT_EQ(x[2], 0.0);  // no obstacles: NaN clearance costs nothing
  EXPECT_DOUBLE_EQ(x[3], 3.0);
  EXPECT_DOUBLE_EQ(x[4], 0.05 * (40 + 200) / 2);
  set("min_separation_m", 20);
  EXPECT_EQ(Residuals(o, r)[0], 0.0);
}

/// The test campaign (absolute scenario path) with `tail` appended, and a job on it.
std::string WriteJobOn(const std::string& name, const std::string& campaign_tail,
                       const std::string& job_body) {
  std::ifstream in(Data("mc-campaign.yaml"));
  std::string text((std::istreambuf_iterator<char>(in)), {});
  text.replace(text.find("scenario: mc-scenario.yaml"), 26,
               "scenario: " + Data("mc-scenario.yaml"));
  const std::string cp =
      std::filesystem::path(::testing::TempDir()) / ("wingman-tune-" + name + "-campaign.yaml");
  std::ofstream(cp) << text << campaign_tail;
  const std::string jp =
      std::filesystem::path(::testing::TempDir()) / ("wingman-tune-" + name + ".yaml");
  std::ofstream(jp) << "campaign: " << cp << "\n" << job_body;
  return jp;
}

const std::string kTwoGains =
    "parameters:\n"
    "  - {path: apf.control.lateral.kp, min: 0.5, max: 8, initial: 0.5}\n"
    "  - {path: apf.follower.k_r1, min: 2000, max: 200000, scale: log}\n";

TEST(Evaluator, AFailedRunScoresAsTheWorstRunOfItsBatchInEveryTerm) {
  const TuningJob j = LoadTuningJob(WriteJobOn(
      "nanrun", "test_faults: {nan: [2]}\n", "training_runs: 6\nvalidation_runs: 6\n" + kTwoGains));
  const BatchResult b = Evaluator(j, 2).Evaluate({{0.5, 20000}}, 0, 6).front();
  ASSERT_EQ(b.records[2].status, "non_finite");
  double sum = 0;
  for (int t = 0; t < kResidualsPerRun; ++t) {
    double worst = 0;
    for (int i = 0; i < 6; ++i) worst = std::max(worst, b.residuals[i * kResidualsPerRun + t]);
    EXPECT_EQ(b.residuals[2 * kResidualsPerRun + t], worst) << "term " << t;
  }
  for (double x : b.residuals) sum += x * x;
  EXPECT_EQ(b.objective, sum / 6);
  EXPECT_GT(b.residuals[2 * kResidualsPerRun + 4], 0.0);  // its formations were never reached
}

/// `runs` records, `with` of them with a collision between F1 and F2.
std::vector<mc::RunRecord> Collisions(long runs, long with) {
  std::vector<mc::RunRecord> out(static_cast<std::size_t>(runs));
  for (long i = 0; i < runs; ++i) {
    mc::RunRecord& r = out[static_cast<std::size_t>(i)];
    r.run_id = i;
    r.status = "ok";
    r.metrics.fill(std::nan(""));
    for (std::size_t c = 0; c < mc::kMetricColumns.size(); ++c) {
      if (std::string(mc::kMetricColumns[c]) == "steps") r.metrics[c] = 1000;  // simulated
    }
    if (i < with) {
      mc::EventRow e;
      e.kind = "collision";
      e.a = 1;
      e.b = 2;
      e.phase = "steady";
      r.events.push_back(e);
    }
  }
  return out;
}

TEST(Judge, ARareEventBoundIsUndecidedOnFewRunsFailsOnClearEvidenceAndPassesOnEnough) {
  mc::Requirement q;
  q.metric = "collision";
  q.stat = "probability_upper95";
  q.max = 0.001;
  // 0 of 64: the exact upper bound is 0.056, but the rate may well be below 0.001.
  auto s = Judge({q}, Collisions(64, 0), false);
  EXPECT_EQ(s[0].verdict, 0);
  EXPECT_GT(s[0].violation, 0);  // the bound itself is not met yet
  // 8 of 64: even the lower bound is far above 0.001: no number of runs will save it.
  s = Judge({q}, Collisions(64, 8), false);
  EXPECT_EQ(s[0].verdict, -1);
  EXPECT_NEAR(s[0].violation, std::log10(s[0].value / 0.001), 1e-12);
  // 0 of 4096 passes (upper bound 0.00090); 1 of 4096 is still undecided, and fails as the
  // last stage.
  s = Judge({q}, Collisions(4096, 0), false);
  EXPECT_EQ(s[0].verdict, 1);
  EXPECT_LT(s[0].violation, 0);
  EXPECT_EQ(Judge({q}, Collisions(4096, 1), false)[0].verdict, 0);
  EXPECT_EQ(Judge({q}, Collisions(4096, 1), true)[0].verdict, -1);
}

TEST(Tune, ConstrainedJobsRaceCandidatesAndPreferTheFeasible) {
  // Campaign requirements: P(collision) upper 95 % <= 0.5 and p5 separation >= 5 m.
  const std::string body = "training_runs: 4\nvalidation_runs: 4\n" + kTwoGains +
                           "constraints: {requirements: campaign, stages: [4, 8, 16]}\n"
                           "optimizer: {method: cobyla, max_evaluations: 12}\n";
  const TuningJob j = LoadTuningJob(WriteJobOn("constrained", "", body));
  EXPECT_EQ(TrainingEnd(j), 16);
  EXPECT_EQ(ValidationFirst(j), 16);
  TuneOptions o1, o2;
  o1.threads = 1;
  o2.threads = 2;
  const TuneResult a = Tune(j, o1), b = Tune(j, o2);
  ExpectSameHistory(a, b);
  long runs = 0;
  for (std::size_t i = 0; i < a.history.size(); ++i) {
    const HistoryEntry& h = a.history[i];
    ASSERT_EQ(h.constraints.size(), 2u);
    EXPECT_TRUE(h.runs == 4 || h.runs == 8 || h.runs == 16) << h.runs;
    bool fails = false, all = true;
    for (const ConstraintState& c : h.constraints) {
      fails |= c.verdict < 0;
      all &= c.verdict > 0;
    }
    // A race ends on a clear failure, on all passing, or at the last stage.
    EXPECT_TRUE(fails || all || h.runs == 16) << i;
    EXPECT_EQ(h.feasible, all);
    runs += h.runs;
  }
  EXPECT_EQ(a.runs_executed, runs + 4 * 4);  // + the four assessments
  if (a.feasible_found) {
    const HistoryEntry& best = a.history[static_cast<std::size_t>(a.best_evaluation - 1)];
    EXPECT_TRUE(best.feasible);
    for (const HistoryEntry& h : a.history) {
      if (h.feasible) {
        EXPECT_GE(h.objective, best.objective);
      }
    }
  }
  // Constraints need a method that takes them.
  EXPECT_NE(LoadError("training_runs: 4\nvalidation_runs: 4\n" + kTwoGains +
                      "constraints: {requirements: campaign, stages: [4, 8]}\n"
                      "optimizer: {method: bobyqa}\n")
                .find("optimizer.method: expected cobyla, auglag_bobyqa, isres or nsga2"),
            std::string::npos)
      << LoadError("training_runs: 4\nvalidation_runs: 4\n" + kTwoGains +
                   "constraints: {requirements: campaign, stages: [4, 8]}\n"
                   "optimizer: {method: bobyqa}\n");
}

// The choice among the feasible candidates is made on fresh runs: the leading ones by
// objective are flown, in rank, on the selection's runs (another seed) until one meets every
// requirement there, which is the result; the same at any thread count.
TEST(Tune, TheSelectionChoosesAmongTheLeadingFeasibleCandidatesOnFreshRuns) {
  const std::string body = "training_runs: 4\nvalidation_runs: 4\n" + kTwoGains +
                           "constraints: {requirements: campaign, stages: [4, 8, 16]}\n"
                           "selection: {candidates: 3, runs: 12}\n"
                           "optimizer: {method: cobyla, max_evaluations: 12}\n";
  const TuningJob j = LoadTuningJob(WriteJobOn("selection", "", body));
  EXPECT_EQ(j.selection.candidates, 3);
  EXPECT_EQ(j.selection.seed, j.campaign.seed + 2);
  EXPECT_TRUE(Disjoint(RunSets(j)));
  std::vector<TuneResult> results;
  for (int threads : {1, 2}) {
    TuneOptions o;
    o.threads = threads;
    o.selection_dir =
        (std::filesystem::path(::testing::TempDir()) / ("selection-" + std::to_string(threads)))
            .string();
    std::filesystem::remove_all(o.selection_dir);
    std::filesystem::create_directories(o.selection_dir);
    results.push_back(Tune(j, o));
    ASSERT_TRUE(results.back().feasible_found);
  }
  const TuneResult& a = results[0];
  ASSERT_FALSE(a.selection.empty());
  ASSERT_LE(a.selection.size(), 3u);
  // The leading feasible candidates, in rank (objective), each once.
  for (std::size_t k = 0; k < a.selection.size(); ++k) {
    const HistoryEntry& h = a.history[static_cast<std::size_t>(a.selection[k].evaluation - 1)];
    EXPECT_TRUE(h.feasible);
    EXPECT_EQ(h.objective, a.selection[k].objective);
    if (k > 0) {
      EXPECT_LE(a.selection[k - 1].objective, a.selection[k].objective);
    }
    EXPECT_TRUE(std::filesystem::exists(a.selection[k].store));
    EXPECT_EQ(a.selection[k].stats.runs, 12);
  }
  const SelectionEntry* first_pass = nullptr;
  for (const SelectionEntry& e : a.selection) {
    if (e.pass && !first_pass) first_pass = &e;
  }
  if (first_pass) {
    EXPECT_EQ(first_pass, &a.selection.back());  // none flown after the first that passes
    EXPECT_EQ(a.best_evaluation, first_pass->evaluation);
    EXPECT_NE(a.choice.find("the lowest objective that met every requirement there"),
              std::string::npos)
        << a.choice;
  } else {
    EXPECT_NE(a.choice.find("none of the"), std::string::npos) << a.choice;
  }
  // Deterministic: the same choice and the same selection verdicts at 2 threads.
  EXPECT_EQ(results[1].best_evaluation, a.best_evaluation);
  ASSERT_EQ(results[1].selection.size(), a.selection.size());
  for (std::size_t k = 0; k < a.selection.size(); ++k) {
    EXPECT_EQ(results[1].selection[k].pass, a.selection[k].pass);
  }
  // Its seed must differ from the certification's.
  EXPECT_NE(LoadError("training_runs: 4\nvalidation_runs: 4\n" + kTwoGains +
                      "constraints: {requirements: campaign, stages: [4, 8]}\n"
                      "selection: {candidates: 2, runs: 8, seed: 9}\n"
                      "certification: {runs: 10, seed: 9}\n"
                      "optimizer: {method: cobyla}\n")
                .find("selection.seed: expected a seed other than the certification's"),
            std::string::npos);
}

TEST(Tune, Nsga2GivesADeterministicParetoFrontAndChoosesOnItWithTheRequirements) {
  const std::string body = "training_runs: 4\nvalidation_runs: 4\n" + kTwoGains +
                           "constraints: {requirements: campaign, stages: [4, 8]}\n"
                           "optimizer: {method: nsga2, population: 8, max_evaluations: 24}\n";
  const TuningJob j = LoadTuningJob(WriteJobOn("nsga2", "", body));
  TuneOptions o1, o2;
  o1.threads = 1;
  o2.threads = 2;
  const TuneResult a = Tune(j, o1), b = Tune(j, o2);
  ExpectSameHistory(a, b);
  EXPECT_GE(a.evaluations, 24);
  EXPECT_EQ(a.front, b.front);
  // The initial candidate is the first individual.
  EXPECT_EQ(a.history[0].values[0], j.parameters[0].initial);
  ASSERT_FALSE(a.front.empty());
  auto dominates = [](const HistoryEntry& x, const HistoryEntry& y) {
    return x.safety <= y.safety && x.performance <= y.performance &&
           (x.safety < y.safety || x.performance < y.performance);
  };
  std::set<int> on_front(a.front.begin(), a.front.end());
  for (int e : a.front) {
    for (const HistoryEntry& h : a.history) {
      EXPECT_FALSE(dominates(h, a.history[static_cast<std::size_t>(e - 1)]))
          << h.evaluation << " dominates front member " << e;
    }
  }
  // Every candidate off the front is dominated by one on it.
  for (const HistoryEntry& h : a.history) {
    if (on_front.count(h.evaluation)) continue;
    bool dominated = false;
    for (int e : a.front) dominated |= dominates(a.history[static_cast<std::size_t>(e - 1)], h);
    bool duplicate = false;  // equal to a front member in both objectives
    for (int e : a.front) {
      const HistoryEntry& f = a.history[static_cast<std::size_t>(e - 1)];
      duplicate |= f.safety == h.safety && f.performance == h.performance;
    }
    EXPECT_TRUE(dominated || duplicate) << h.evaluation;
  }
  EXPECT_TRUE(on_front.count(a.best_evaluation)) << a.choice;
  EXPECT_FALSE(a.choice.empty());
  for (const HistoryEntry& h : a.history) {
    EXPECT_DOUBLE_EQ(h.objective, h.safety + h.performance);
  }
}

TEST(Tune, AKilledJobResumesFromItsJournalToTheSameResult) {
  const TuningJob j = LoadTuningJob(Data("tune-job.yaml"));
  const std::string journal =
      std::filesystem::path(::testing::TempDir()) / "wingman-tune-journal.tsv";
  std::filesystem::remove(journal);
  TuneOptions whole;
  whole.threads = 2;
  const TuneResult ref = Tune(j, whole);
  // The same job stopped after 5 evaluations (as a kill would), with a torn sixth line.
  TuneOptions first = whole;
  first.journal_path = journal;
  first.progress = [](const HistoryEntry& h, double) {
    if (h.evaluation == 5) throw std::runtime_error("killed");
  };
  EXPECT_THROW((void)Tune(j, first), std::runtime_error);
  std::ofstream(journal, std::ios::app) << "6\t0x1p+0\t6\t1";  // a torn write
  TuneOptions second = whole;
  second.journal_path = journal;
  const TuneResult r = Tune(j, second);
  EXPECT_EQ(r.resumed_evaluations, 5);
  ExpectSameHistory(r, ref);
  EXPECT_EQ(r.best_validation.objective, ref.best_validation.objective);
  EXPECT_EQ(r.runs_executed, ref.runs_executed);
  EXPECT_EQ(r.stop_reason, ref.stop_reason);
  // A journal of another job is refused, not replayed.
  TuningJob other = j;
  other.hash = "0123456789abcdef";
  try {
    (void)Tune(other, second);
    ADD_FAILURE() << "another job's journal was accepted";
  } catch (const JournalError& e) {
    EXPECT_NE(std::string(e.what()).find("another job"), std::string::npos) << e.what();
  }
}

TEST(RunSets, TrainingValidationAndCertificationNeverOverlap) {
  TuningJob j = LoadTuningJob(WriteJobOn(
      "sets", "",
      "training_runs: 4\nvalidation_runs: 4\n" + kTwoGains + "certification: {runs: 30}\n"));
  const std::vector<RunSet> s = RunSets(j);
  ASSERT_EQ(s.size(), 3u);
  EXPECT_EQ(s[1].first, 4);
  EXPECT_EQ(s[2].seed, j.campaign.seed + 1);  // fresh scenarios: another seed
  EXPECT_TRUE(Disjoint(s));
  std::vector<RunSet> bad = s;
  bad[2].seed = j.campaign.seed;
  EXPECT_FALSE(Disjoint(bad));
  EXPECT_NE(LoadError("training_runs: 4\nvalidation_runs: 4\n" + kTwoGains +
                      "certification: {runs: 30, seed: 7}\n")
                .find("certification.seed: expected a seed other than the campaign's"),
            std::string::npos);
}

TEST(Evaluator, BitIdenticalAtAnyThreadCountAndPerCandidate) {
  const TuningJob j = LoadTuningJob(Data("tune-job.yaml"));
  const std::vector<std::vector<double>> cands = {{0.5, 20000}, {4, 5000}, {8, 150000}};
  const std::vector<BatchResult> one = Evaluator(j, 1).Evaluate(cands, 0, 6);
  const std::vector<BatchResult> two = Evaluator(j, 2).Evaluate(cands, 0, 6);
  ASSERT_EQ(one.size(), 3u);
  for (std::size_t c = 0; c < 3; ++c) {
    EXPECT_EQ(one[c].objective, two[c].objective);
    EXPECT_EQ(one[c].residuals, two[c].residuals);
    ASSERT_EQ(one[c].records.size(), 6u);
    for (std::size_t i = 0; i < 6; ++i) EXPECT_EQ(one[c].records[i].run_id, static_cast<long>(i));
  }
  // A candidate evaluated alone gives the bits it gave in the batch.
  EXPECT_EQ(Evaluator(j, 2).Evaluate({cands[1]}, 0, 6)[0].objective, one[1].objective);
  // The gains reach the simulation: different candidates, different objectives.
  EXPECT_NE(one[0].objective, one[1].objective);
  EXPECT_NE(one[1].objective, one[2].objective);
}

// A tuning batch (three candidates, common random numbers) on each SIMD path: the same bits.
TEST(Evaluator, BitIdenticalOnEverySimdPath) {
  const TuningJob j = LoadTuningJob(Data("tune-job.yaml"));
  const std::vector<std::vector<double>> cands = {{0.5, 20000}, {4, 5000}, {8, 150000}};
  const SimdPath active = ActiveSimdPath();
  SetSimdPath(SimdPath::kScalar);
  const std::vector<BatchResult> want = Evaluator(j, 2).Evaluate(cands, 0, 6);
  for (SimdPath p : SupportedSimdPaths()) {
    SCOPED_TRACE(SimdPathName(p));
    SetSimdPath(p);
    const std::vector<BatchResult> got = Evaluator(j, 2).Evaluate(cands, 0, 6);
    ASSERT_EQ(got.size(), want.size());
    for (std::size_t c = 0; c < want.size(); ++c) {
      EXPECT_EQ(got[c].objective, want[c].objective);
      EXPECT_EQ(got[c].residuals, want[c].residuals);
    }
  }
  SetSimdPath(active);
}

void ExpectTunedWithinBounds(const TuningJob& j, const TuneResult& r) {
  ASSERT_GT(r.evaluations, 2);
  EXPECT_LE(r.evaluations, j.optimizer.max_evaluations + 1 + static_cast<int>(j.parameters.size()));
  EXPECT_EQ(r.history.front().objective, r.initial_training.objective);  // starts at the initial
  EXPECT_LT(r.best_training.objective, r.initial_training.objective);
  for (const HistoryEntry& h : r.history) {
    for (std::size_t i = 0; i < h.values.size(); ++i) {
      EXPECT_GE(h.values[i], j.parameters[i].min);
      EXPECT_LE(h.values[i], j.parameters[i].max);
    }
    EXPECT_GE(h.objective, r.best_training.objective);  // best is the lowest evaluated
  }
  EXPECT_EQ(r.initial_validation.stats.runs, j.validation_runs);
  EXPECT_EQ(r.best_validation.stats.runs, j.validation_runs);
  EXPECT_EQ(r.best_validation.gate.size(), j.campaign.requirements.size());
}

TEST(Tune, BobyqaImprovesTheWeakStartAndIsDeterministic) {
  const TuningJob j = LoadTuningJob(Data("tune-job.yaml"));
  TuneOptions o1, o2;
  o1.threads = 1;
  o2.threads = 2;
  const TuneResult a = Tune(j, o1), b = Tune(j, o2);
  ExpectTunedWithinBounds(j, a);
  EXPECT_GT(a.best_training.values[0], 2.0);  // the weak lateral gain was raised
  // The validation runs were never seen by the optimiser, and the gain helps there too.
  EXPECT_LT(a.best_validation.objective, a.initial_validation.objective);
  ExpectSameHistory(a, b);
  EXPECT_EQ(a.best_validation.objective, b.best_validation.objective);
  EXPECT_EQ(a.stop_reason, b.stop_reason);
}

TEST(Tune, CeresLeastSquaresImprovesTheWeakStart) {
  TuningJob j = LoadTuningJob(Data("tune-job.yaml"));
  j.optimizer.method = Method::kCeresLm;
  j.optimizer.max_evaluations = 40;
  TuneOptions o;
  o.threads = 2;
  const TuneResult r = Tune(j, o);
  ExpectTunedWithinBounds(j, r);
  EXPECT_EQ(r.method, "ceres_lm");
  // Points Ceres returns to are answered from memory, not flown again.
  for (std::size_t a = 0; a < r.history.size(); ++a) {
    for (std::size_t b = a + 1; b < r.history.size(); ++b) {
      EXPECT_NE(r.history[a].values, r.history[b].values) << a << " and " << b;
    }
  }
  EXPECT_FALSE(r.stop_reason.empty());
}

TEST(Tune, GlobalMlslSearchIsDeterministicAndNoWorseThanTheStart) {
  TuningJob j = LoadTuningJob(Data("tune-job.yaml"));
  j.optimizer.method = Method::kMlslBobyqa;
  j.optimizer.max_evaluations = 40;
  TuneOptions o1, o2;
  o1.threads = 1;
  o2.threads = 2;
  const TuneResult a = Tune(j, o1), b = Tune(j, o2);
  ExpectTunedWithinBounds(j, a);
  EXPECT_FALSE(a.converged);  // MLSL ends on its budget
  ExpectSameHistory(a, b);
  // It samples the whole box, not only around the start: some candidate lies far from it.
  double farthest = 0;
  for (const HistoryEntry& h : a.history) {
    farthest = std::max(farthest, std::abs(ToUnit(j.parameters[1], h.values[1]) - 0.5));
  }
  EXPECT_GT(farthest, 0.25);
}

TEST(Tune, EvaluationBudgetStopsAndIsReportedNotConverged) {
  TuningJob j = LoadTuningJob(Data("tune-job.yaml"));
  j.optimizer.max_evaluations = 4;
  j.optimizer.ftol_rel = 0;
  j.optimizer.xtol = 1e-12;
  const TuneResult r = Tune(j, TuneOptions{});
  EXPECT_EQ(r.evaluations, 4);
  EXPECT_FALSE(r.converged);
  EXPECT_NE(r.stop_reason.find("max_evaluations"), std::string::npos) << r.stop_reason;
}

TEST(TunedCampaign, FliesExactlyWhatTheTunerEvaluated) {
  const TuningJob j = LoadTuningJob(Data("tune-job.yaml"));
  const std::vector<double> best = {5.25, 31000};
  const std::string path =
      std::filesystem::path(::testing::TempDir()) / "wingman-tuned-campaign.yaml";
  std::ofstream(path) << TunedCampaignYaml(j, best);
  const mc::CampaignSpec c = mc::LoadCampaign(path);
  EXPECT_EQ(c.name, "mc-test-tuned");
  ASSERT_EQ(c.overrides.size(), 2u);
  EXPECT_EQ(c.overrides[0].path, "apf.control.lateral.kp");
  EXPECT_EQ(c.overrides[0].value, 5.25);
  const mc::RunContext ctx = mc::MakeRunContext(c);
  const std::vector<BatchResult> ev = Evaluator(j, 2).Evaluate({best}, 7, 3);
  for (long run = 7; run < 10; ++run) {
    std::string diff;
    EXPECT_TRUE(mc::SameBits(mc::ExecuteRun(c, ctx, run), ev[0].records[run - 7], &diff)) << diff;
  }
  // A campaign's overrides must be numbers at keys the scenario knows.
  std::string text = TunedCampaignYaml(j, best);
  std::ofstream(path) << text.replace(text.find("5.25"), 4, "fast");
  try {
    (void)mc::LoadCampaign(path);
    ADD_FAILURE() << "a non-numeric override was accepted";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("overrides.apf.control.lateral.kp"), std::string::npos)
        << e.what();
  }
}

TEST(Tune, AnExceptionInsideTheOptimiserReachesTheCallerWithItsMessage) {
  for (Method m : {Method::kBobyqa, Method::kCeresLm}) {
    TuningJob j = LoadTuningJob(Data("tune-job.yaml"));
    j.optimizer.method = m;
    TuneOptions o;
    o.progress = [](const HistoryEntry& h, double) {
      if (h.evaluation == 3) throw std::runtime_error("disk full while logging");
    };
    try {
      (void)Tune(j, o);
      ADD_FAILURE() << MethodName(m) << ": the exception was swallowed";
    } catch (const std::runtime_error& e) {
      EXPECT_EQ(std::string(e.what()), "disk full while logging") << MethodName(m);
    }
  }
}

/// A campaign on a copy of the test scenario with `extra_apf` added under `apf:`.
std::string WriteCampaign(const std::string& name, const std::string& extra_apf,
                          const std::string& campaign_tail) {
  const auto dir = std::filesystem::path(::testing::TempDir());
  std::ifstream in(Data("mc-scenario.yaml"));
  std::string scen((std::istreambuf_iterator<char>(in)), {});
  const std::size_t at = scen.find("apf:\n") + 5;
  scen.insert(at, extra_apf);
  const std::string sp = dir / ("wingman-" + name + "-scenario.yaml");
  std::ofstream(sp) << scen;
  const std::string cp = dir / ("wingman-" + name + "-campaign.yaml");
  std::ofstream(cp) << "name: " << name << "\nscenario: " << sp << "\nruns: 4\nseed: 3\n"
                    << campaign_tail;
  return cp;
}

std::string CampaignError(const std::string& path) {
  try {
    (void)mc::LoadCampaign(path);
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "";
}

TEST(CampaignOverrides, DoNotWriteThroughYamlAliases) {
  const std::string c =
      WriteCampaign("alias", "  leader: &g {k_r1: 20000, k_r2: 10}\n  follower: *g\n",
                    "overrides: {apf.follower.k_r1: 5000}\ndispersions:\n"
                    "  - {path: apf.leader.k_r2, dist: uniform, min: 11, max: 12}\n");
  const mc::CampaignSpec spec = mc::LoadCampaign(c);
  const ScenarioSpec s = mc::SampleRun(spec, mc::MakeLatinHypercube(spec), 1).scenario;
  EXPECT_EQ(s.apf.leader.k_r1, 20000);
  EXPECT_EQ(s.apf.follower.k_r1, 5000);
  EXPECT_GT(s.apf.leader.k_r2, 11);
  EXPECT_EQ(s.apf.follower.k_r2, 10);
}

TEST(CampaignOverrides, BadInputIsLocated) {
  EXPECT_NE(CampaignError(WriteCampaign("dupov", "", "overrides: {apf.k_a: 5, apf.k_a: 0.5}\n"))
                .find("overrides.apf.k_a: duplicate key"),
            std::string::npos);
  // A broken scenario named by its file, also when the campaign samples it.
  const std::string broken = WriteCampaign("broken", "  grid: [1, 2\n", "");
  const std::string e = CampaignError(broken);
  EXPECT_NE(e.find("wingman-broken-scenario.yaml"), std::string::npos) << e;
  EXPECT_NE(e.find("not valid YAML"), std::string::npos) << e;
}

TEST(TuneCli, WritesResultsAndRejectsABadJob) {
  const std::filesystem::path dir =
      std::filesystem::path(::testing::TempDir()) / "wingman-tune-cli";
  std::filesystem::remove_all(dir);
  const std::string cmd = std::string(WINGMAN_BINARY) + " tune " + Data("tune-job.yaml") +
                          " --out " + dir.string() + " --quiet --threads 2 > " +
                          (dir.string() + ".out") + " 2>&1";
  ASSERT_EQ(std::system(cmd.c_str()), 0);
  std::ifstream in(dir / "tuning.json");
  const nlohmann::json j = nlohmann::json::parse(in);
  EXPECT_EQ(j["job"], "tune-test");
  EXPECT_EQ(j["parameters"].size(), 2u);
  EXPECT_LT(j["best"]["training"]["objective"].get<double>(),
            j["initial"]["training"]["objective"].get<double>());
  EXPECT_EQ(j["history"].size(), j["evaluations"].get<std::size_t>());
  std::ifstream yaml(dir / "tuned.yaml");
  std::string text((std::istreambuf_iterator<char>(yaml)), {});
  EXPECT_NE(text.find("apf.control.lateral.kp: "), std::string::npos);
  EXPECT_TRUE(std::filesystem::exists(dir / "tuned-campaign.yaml"));
  std::ifstream csv(dir / "history.csv");
  std::string header;
  std::getline(csv, header);
  EXPECT_EQ(header, "evaluation,wall_s,objective,apf.control.lateral.kp,apf.follower.k_r1");

  const std::string bad = WriteJob("cli-bad", "training_runs: 4\nparameters: []\n");
  const std::string out = dir.string() + ".bad";
  const int rc = std::system((std::string(WINGMAN_BINARY) + " tune " + bad + " --out " +
                              dir.string() + "-bad > " + out + " 2>&1")
                                 .c_str());
  EXPECT_EQ(WEXITSTATUS(rc), 2);
  std::ifstream msg(out);
  std::string m((std::istreambuf_iterator<char>(msg)), {});
  EXPECT_NE(m.find("wingman-tune-cli-bad.yaml"), std::string::npos) << m;
  EXPECT_NE(m.find("parameters"), std::string::npos) << m;
}

TEST(TuneCli, ASecondTunerOfOneDirectoryIsRefusedAtOnce) {
  const std::filesystem::path dir =
      std::filesystem::path(::testing::TempDir()) / "wingman-tune-two";
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  std::ofstream(dir / "journal.tsv") << "a first tuner's journal\n";
  // This process is the first tuner of the directory: --fresh must not touch its files.
  const mc::WriterLock first((dir / "journal.tsv").string());
  const std::string out = dir.string() + ".out";
  const int rc = std::system((std::string(WINGMAN_BINARY) + " tune " + Data("tune-job.yaml") +
                              " --fresh --out " + dir.string() + " --quiet > " + out + " 2>&1")
                                 .c_str());
  EXPECT_EQ(WEXITSTATUS(rc), 2);
  std::ifstream msg(out);
  const std::string m((std::istreambuf_iterator<char>(msg)), {});
  EXPECT_NE(m.find("journal.tsv is being written by process " + std::to_string(::getpid())),
            std::string::npos)
      << m;
  std::ifstream journal(dir / "journal.tsv");
  EXPECT_EQ(std::string((std::istreambuf_iterator<char>(journal)), {}),
            "a first tuner's journal\n");
}

std::string FileText(const std::filesystem::path& p) {
  std::ifstream in(p);
  return std::string((std::istreambuf_iterator<char>(in)), {});
}

/// tuning.json without what depends on the clock or on being resumed.
nlohmann::json Timeless(const std::filesystem::path& dir) {
  nlohmann::json j = nlohmann::json::parse(FileText(dir / "tuning.json"));
  for (const char* k : {"wall_s", "evaluations_per_minute", "resumed_evaluations"}) j.erase(k);
  for (auto& h : j["history"]) h.erase("wall_s");
  return j;
}

TEST(TuneCli, SigkilledMidJobResumesToTheSameFilesAndCertifies) {
  const std::string job = WriteJobOn(
      "kill", "",
      "training_runs: 12\nvalidation_runs: 8\n" + kTwoGains +
          "certification: {runs: 10}\noptimizer: {method: bobyqa, max_evaluations: 30}\n");
  const auto tmp = std::filesystem::path(::testing::TempDir());
  const std::filesystem::path whole = tmp / "wingman-tune-whole",
                              killed = tmp / "wingman-tune-killed";
  std::filesystem::remove_all(whole);
  std::filesystem::remove_all(killed);
  const std::string run =
      std::string(WINGMAN_BINARY) + " tune " + job + " --threads 2 --quiet --out ";
  ASSERT_EQ(std::system((run + whole.string() + " >/dev/null 2>&1").c_str()), 0);
  const pid_t pid = fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    execl(WINGMAN_BINARY, WINGMAN_BINARY, "tune", job.c_str(), "--out", killed.c_str(), "--threads",
          "2", "--quiet", static_cast<char*>(nullptr));
    _exit(127);
  }
  // Kill once a few evaluations are journaled: mid-optimisation.
  for (int i = 0; i < 20000; ++i) {
    const std::string j = FileText(killed / "journal.tsv");
    if (std::count(j.begin(), j.end(), '\n') >= 4) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  kill(pid, SIGKILL);
  int status = 0;
  waitpid(pid, &status, 0);
  ASSERT_TRUE(WIFSIGNALED(status)) << "the job ended before the kill";
  EXPECT_FALSE(std::filesystem::exists(killed / "tuning.json"));
  ASSERT_EQ(std::system((run + killed.string() + " > " + killed.string() + ".out 2>&1").c_str()),
            0);
  EXPECT_NE(FileText(killed.string() + ".out").find("resumed: "), std::string::npos);
  EXPECT_EQ(FileText(whole / "tuned.yaml"), FileText(killed / "tuned.yaml"));
  EXPECT_EQ(Timeless(whole), Timeless(killed));
  const nlohmann::json j = Timeless(whole);
  EXPECT_EQ(j["certification"]["runs"], 10);
  EXPECT_TRUE(j["run_sets_disjoint"].get<bool>());
  EXPECT_EQ(j["run_sets"][2]["seed"], 8);  // the campaign's seed 7, + 1
  EXPECT_TRUE(std::filesystem::exists(whole / "certification.db"));
}

}  // namespace
}  // namespace wingman::tune
