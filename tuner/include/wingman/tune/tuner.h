#pragma once
/// The gain tuner: evaluates candidate parameter sets on a fixed batch of campaign runs
/// (common random numbers: the same run ids for every candidate), minimises the mean-square
/// residual with NLopt (derivative-free) or Ceres (least squares on forward differences), and
/// validates the best candidate on runs it never saw.

#include <functional>
#include <string>
#include <vector>

#include "wingman/mc/record.h"
#include "wingman/mc/runner.h"
#include "wingman/mc/stats.h"
#include "wingman/tune/job.h"

namespace wingman::tune {

/// The residuals of one run (kResidualsPerRun of them, in ObjectiveSpec order).
[[nodiscard]] std::array<double, kResidualsPerRun> Residuals(const ObjectiveSpec& o,
                                                             const mc::RunRecord& r);

/// A batch evaluated for one candidate: its records (run-id order) and the objective.
struct BatchResult {
  std::vector<mc::RunRecord> records;
  std::vector<double> residuals;  ///< kResidualsPerRun per run, run-id order
  double objective{0};            ///< mean over runs of the sum of squared residuals
};

/// Evaluates candidates (parameter values, file units) on run ids [first, first + count) of
/// the job's campaign, all (candidate, run) pairs spread over `threads` OpenMP threads.
/// Bit-identical for any thread count: every reduction runs in run-id order.
class Evaluator {
 public:
  Evaluator(const TuningJob& job, int threads);
  [[nodiscard]] std::vector<BatchResult> Evaluate(
      const std::vector<std::vector<double>>& candidates, long first, long count) const;
  [[nodiscard]] long runs_executed() const { return runs_executed_; }

 private:
  const TuningJob& job_;
  mc::RunContext ctx_;
  int threads_;
  mutable long runs_executed_{0};
};

/// One objective evaluation of the optimisation, in order.
struct HistoryEntry {
  int evaluation{0};
  std::vector<double> values;  ///< file units
  double objective{0};
  double wall_s{0};  ///< since the start
};

/// A candidate's outcome on one batch: objective, campaign statistics and requirements.
struct Assessment {
  std::vector<double> values;
  double objective{0};
  mc::CampaignStats stats;
  std::vector<mc::GateResult> gate;
};

struct TuneResult {
  std::string method;
  std::string stop_reason;  ///< the optimizer's own words
  bool converged{false};    ///< stopped on its tolerances, not on a budget or an error
  int evaluations{0};
  long runs_executed{0};
  double wall_s{0};
  std::vector<HistoryEntry> history;
  Assessment initial_training, best_training, initial_validation, best_validation;
};

struct TuneOptions {
  int threads{0};  ///< 0: all cores
  std::function<void(const HistoryEntry&, double best)> progress;
};

/// Runs the job: optimises on the training runs, then assesses the initial and the best
/// candidates on the training and the validation runs.
[[nodiscard]] TuneResult Tune(const TuningJob& job, const TuneOptions& opt);

/// Assesses one candidate on run ids [first, first + count).
[[nodiscard]] Assessment Assess(const TuningJob& job, const Evaluator& ev,
                                const std::vector<double>& values, long first, long count);

}  // namespace wingman::tune
