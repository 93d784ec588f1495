#pragma once
/// Tuning jobs: which scenario keys to tune within which bounds, over which runs of a
/// campaign (training and validation), against which objective, with which optimizer.
/// Format: docs/TUNING.md.

#include <string>
#include <vector>

#include "wingman/mc/campaign.h"

namespace wingman::tune {

enum class Scale { kLinear, kLog };

/// One tuned value: a numeric scenario key (in the file's units) and its bounds.
struct Parameter {
  std::string path;
  double min{0}, max{0}, initial{0};
  Scale scale{Scale::kLinear};
  std::string origin;  ///< file:line of the entry
  int line{0};         ///< of the entry in the job file
};

/// Per-run residuals; the objective is their mean square over the runs of a batch.
/// Each weight multiplies a quantity in the metric's own unit; a weight of 0 drops the term.
/// A run whose status is not ok scores, term by term, at least as badly as the worst run of
/// its batch (its own metrics, up to the failure, where they are worse).
struct ObjectiveSpec {
  double separation_below_m{15}, separation_weight{1};  ///< w (below - min_separation)+
  double no_fly_below_m{100}, no_fly_weight{1};         ///< w (below - no-fly clearance)+
  double obstacle_below_m{10}, obstacle_weight{1};      ///< w (below - obstacle clearance)+
  double formation_error_weight{0.1};                   ///< w rms formation error
  double time_weight{0.05};                             ///< w mean time to the commanded formations
  double not_reached_s{200};  ///< ... counting one never reached as this long
};
inline constexpr int kResidualsPerRun = 5;

/// Requirements as constraints (docs/TUNING.md, "Constraints and racing"): a candidate is
/// flown on the first `stages[0]` training runs, then on more (cumulative run ids
/// [0, stages[k])) while some requirement is undecided, i.e. its 95 % interval straddles the
/// bound; it stops at the first stage where one clearly fails or all clearly pass.
struct ConstraintSpec {
  std::vector<mc::Requirement> requirements;  ///< empty: unconstrained
  std::string source;                         ///< "campaign" or the job file
  std::vector<long> stages;                   ///< increasing; stages[0] == training_runs
};

/// The final candidate flown on fresh scenarios: the campaign with another seed (no
/// (seed, run id) pair of training or validation), stored as a campaign store.
struct CertificationSpec {
  long runs{0};  ///< 0: no certification
  std::uint64_t seed{0};
};

/// The choice among the feasible candidates, made on fresh runs (against the winner's curse):
/// the `candidates` lowest objectives that met every requirement on the training runs are each
/// flown on `runs` runs of the campaign drawn with `seed`, and the lowest objective of those
/// that meet every requirement there is the result.
struct SelectionSpec {
  int candidates{0};  ///< 0: no selection (the lowest feasible objective on training)
  long runs{0};
  std::uint64_t seed{0};
};

/// NLopt local (BOBYQA, COBYLA, Nelder-Mead, Sbplx), NLopt global (MLSL over a Sobol sequence
/// with BOBYQA searches from the promising points), Ceres least squares (LM, dogleg).
/// With constraints: COBYLA, the augmented Lagrangian around BOBYQA and ISRES (global).
enum class Method {
  kBobyqa,
  kCobyla,
  kNelderMead,
  kSbplx,
  kMlslBobyqa,
  kCeresLm,
  kCeresDogleg,
  kAuglagBobyqa,
  kIsres,
  kNsga2,  ///< pagmo: multi-objective (safety, performance), a Pareto front
  kCmaes,  ///< pagmo: covariance-matrix adaptation, for a noisy single objective
  kXnes    ///< pagmo: exponential natural evolution strategy, likewise
};
/// True for pagmo's population methods.
[[nodiscard]] bool IsPopulationMethod(Method m);
/// True for the methods that take inequality constraints.
[[nodiscard]] bool TakesConstraints(Method m);

struct OptimizerSpec {
  Method method{Method::kBobyqa};
  int max_evaluations{2000};     ///< objective evaluations (one batch of training runs each)
  double max_time_s{1800};       ///< wall clock
  double xtol{1e-3};             ///< step in normalised coordinates (fraction of each range)
  double ftol_rel{1e-4};         ///< relative change of the objective
  double initial_step{0.1};      ///< NLopt's first step, normalised
  double difference_step{0.02};  ///< Ceres' forward-difference step, normalised
  long max_runs{0};              ///< simulated runs in all (racing included); 0: no limit
  int population{24};            ///< pagmo methods: candidates per generation
};

struct TuningJob {
  std::string file, name;
  std::string hash;  ///< of the job's text and its campaign's (the journal's key)
  mc::CampaignSpec campaign;
  long training_runs{0};    ///< run ids [0, training_runs): the objective's batch
  long validation_runs{0};  ///< run ids [ValidationFirst(), + validation_runs)
  ConstraintSpec constraints;
  CertificationSpec certification;
  SelectionSpec selection;
  std::vector<Parameter> parameters;
  ObjectiveSpec objective;
  OptimizerSpec optimizer;
};

/// Reads a job file and its campaign; checks every parameter against the scenario by
/// sampling run 0 at the initial point and at both bounds. Throws ConfigError naming file,
/// line and key.
[[nodiscard]] TuningJob LoadTuningJob(const std::string& path);
/// The same from a job's text and its campaign, already loaded (`campaign_path` is what the
/// job's `campaign:` names; checked against `campaign.file`'s name only in messages). No
/// file is read: the fuzzer's entry point.
[[nodiscard]] TuningJob ParseTuningJob(const std::string& text, const std::string& file,
                                       const mc::CampaignSpec& campaign);

[[nodiscard]] const char* MethodName(Method m);

/// The last training run id + 1: racing stages included.
[[nodiscard]] long TrainingEnd(const TuningJob& job);
/// The first validation run id (after every training run, racing included).
[[nodiscard]] inline long ValidationFirst(const TuningJob& job) { return TrainingEnd(job); }

/// A set of runs a job flies: run ids [first, first + count) of the campaign drawn with `seed`.
struct RunSet {
  std::string name;  ///< training, validation, certification
  std::uint64_t seed{0};
  long first{0}, count{0};
};
/// The job's training (racing included), validation and certification runs.
[[nodiscard]] std::vector<RunSet> RunSets(const TuningJob& job);
/// True when no (seed, run id) is in two of the sets.
[[nodiscard]] bool Disjoint(const std::vector<RunSet>& sets);

/// The campaign the certification flies: the job's campaign with the certification's seed
/// and run count, the tuned values as overrides, renamed `<name>-certification`.
[[nodiscard]] std::string CertificationCampaignYaml(const TuningJob& job,
                                                    const std::vector<double>& values);
/// The same for the selection's runs of one candidate (`evaluation`), `<name>-selection-<k>`.
[[nodiscard]] std::string SelectionCampaignYaml(const TuningJob& job,
                                                const std::vector<double>& values, int evaluation);

/// Normalised coordinate u in [0, 1] of a parameter value, and back.
[[nodiscard]] double ToUnit(const Parameter& p, double value);
[[nodiscard]] double FromUnit(const Parameter& p, double u);

/// The overrides that set every parameter to `values`.
[[nodiscard]] std::vector<mc::Override> Overrides(const TuningJob& job,
                                                  const std::vector<double>& values);

/// The job's campaign with `values` as its `overrides:` (merged with any it had), renamed
/// `<name>-tuned` and its scenario path made absolute: a campaign file that flies the tuned
/// gains (`wingman mc`), for a full-size check and a comparison report.
[[nodiscard]] std::string TunedCampaignYaml(const TuningJob& job,
                                            const std::vector<double>& values);

}  // namespace wingman::tune
