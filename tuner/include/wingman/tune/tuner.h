#pragma once
/// The gain tuner: evaluates candidate parameter sets on a fixed batch of campaign runs
/// (common random numbers: the same run ids for every candidate), minimises the mean-square
/// residual with NLopt (derivative-free) or Ceres (least squares on forward differences), and
/// validates the best candidate on runs it never saw.

#include <functional>
#include <stdexcept>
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

/// A requirement judged on a growing batch (racing): how it stands after `runs` runs.
struct ConstraintState {
  double value{0};      ///< the requirement's own statistic (NaN: no run has a value)
  double violation{0};  ///< > 0 violated, <= 0 met; normalised (docs/TUNING.md)
  int verdict{0};       ///< -1 fails whatever more runs say, +1 passes, 0 undecided
};

/// Each requirement on `records` (run-id order) of a race: its value, its normalised violation
/// and whether more runs could change its verdict (`last`: no more runs will come).
[[nodiscard]] std::vector<ConstraintState> Judge(const std::vector<mc::Requirement>& reqs,
                                                 const std::vector<mc::RunRecord>& records,
                                                 bool last);

/// One objective evaluation of the optimisation, in order.
struct HistoryEntry {
  int evaluation{0};
  std::vector<double> values;  ///< file units
  double objective{0};         ///< safety + performance
  double safety{0};       ///< mean over the runs of the squared separation, no-fly, obstacle terms
  double performance{0};  ///< ... of the squared formation error and time to formation terms
  double wall_s{0};       ///< since the start (of the first process, when resumed)
  long runs{0};           ///< training runs flown for it (the racing stage it reached)
  std::vector<ConstraintState> constraints;  ///< one per requirement, when constrained
  bool feasible{true};                       ///< every constraint met at the stage reached
  bool resumed{false};                       ///< read from the journal, not flown in this process
};

/// A candidate's outcome on one batch: objective, campaign statistics and requirements.
struct Assessment {
  std::vector<double> values;
  double objective{0};
  mc::CampaignStats stats;
  std::vector<mc::GateResult> gate;
};

/// One candidate of the selection (SelectionSpec), flown on the selection's fresh runs.
struct SelectionEntry {
  int evaluation{0};
  double objective{0};  ///< on the training runs
  std::vector<double> values;
  std::string store;  ///< DIR/selection-<evaluation>.db
  mc::CampaignStats stats;
  std::vector<mc::GateResult> gate;
  bool pass{false};  ///< every requirement met on the selection's runs
};

struct TuneResult {
  std::string method;
  std::string stop_reason;  ///< the optimizer's own words
  bool converged{false};    ///< stopped on its tolerances, not on a budget or an error
  int evaluations{0};
  int resumed_evaluations{0};  ///< of which read from the journal
  long runs_executed{0};       ///< every simulated run of the job (journaled ones included)
  double wall_s{0};
  std::vector<HistoryEntry> history;
  int best_evaluation{0};     ///< 0: no evaluation beat the initial point
  bool feasible_found{true};  ///< a constrained job: some candidate met every requirement
  std::vector<int> front;     ///< nsga2: the evaluations on the Pareto front (safety, performance)
  std::string choice;         ///< why the best candidate is the best
  std::vector<SelectionEntry> selection;  ///< the leading candidates on fresh runs, in rank
  Assessment initial_training, best_training, initial_validation, best_validation;
};

struct TuneOptions {
  int threads{0};  ///< 0: all cores
  std::function<void(const HistoryEntry&, double best)> progress;
  /// Append-only record of every evaluation; when it exists the job resumes from it (the
  /// optimiser replays its path, answered from the journal, then goes on). Empty: none.
  std::string journal_path;
  /// Where the selection's campaigns and stores go (SelectionSpec; resumed when they exist).
  std::string selection_dir{"."};
  /// A line on what the tuner does between evaluations (the selection's flights).
  std::function<void(const std::string&)> note;
};

/// The error of a journal that belongs to another job or is damaged.
class JournalError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Runs the job: optimises on the training runs, then assesses the initial and the best
/// candidates on the training and the validation runs.
[[nodiscard]] TuneResult Tune(const TuningJob& job, const TuneOptions& opt);

/// Flies `values` on the certification runs (CertificationCampaignYaml) into the campaign
/// store `store_path` (resumable like any `wingman mc` store) and assesses them.
struct Certification {
  std::string campaign_yaml;
  mc::RunnerSummary summary;
  mc::CampaignStats stats;
  std::vector<mc::GateResult> gate;
  bool pass{false};
};
/// Writes `dir`/certification-campaign.yaml and flies it into `dir`/certification.db.
[[nodiscard]] Certification Certify(const TuningJob& job, const std::vector<double>& values,
                                    const std::string& dir, int threads);

/// Assesses one candidate on run ids [first, first + count).
[[nodiscard]] Assessment Assess(const TuningJob& job, const Evaluator& ev,
                                const std::vector<double>& values, long first, long count);

}  // namespace wingman::tune
