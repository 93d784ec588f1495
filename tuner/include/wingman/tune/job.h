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
struct ObjectiveSpec {
  double separation_below_m{15}, separation_weight{1};  ///< w (below - min_separation)+
  double no_fly_below_m{100}, no_fly_weight{1};         ///< w (below - no-fly clearance)+
  double obstacle_below_m{10}, obstacle_weight{1};      ///< w (below - obstacle clearance)+
  double formation_error_weight{0.1};                   ///< w rms formation error
  double time_weight{0.05};                             ///< w mean time to the commanded formations
  double not_reached_s{200};     ///< ... counting one never reached as this long
  double failure_residual{100};  ///< the only residual of a run whose status is not ok
};
inline constexpr int kResidualsPerRun = 6;

/// NLopt local (BOBYQA, COBYLA, Nelder-Mead, Sbplx), NLopt global (MLSL over a Sobol sequence
/// with BOBYQA searches from the promising points), Ceres least squares (LM, dogleg).
enum class Method { kBobyqa, kCobyla, kNelderMead, kSbplx, kMlslBobyqa, kCeresLm, kCeresDogleg };

struct OptimizerSpec {
  Method method{Method::kBobyqa};
  int max_evaluations{2000};     ///< objective evaluations (one batch of training runs each)
  double max_time_s{1800};       ///< wall clock
  double xtol{1e-3};             ///< step in normalised coordinates (fraction of each range)
  double ftol_rel{1e-4};         ///< relative change of the objective
  double initial_step{0.1};      ///< NLopt's first step, normalised
  double difference_step{0.02};  ///< Ceres' forward-difference step, normalised
};

struct TuningJob {
  std::string file, name;
  mc::CampaignSpec campaign;
  long training_runs{0};    ///< run ids [0, training_runs)
  long validation_runs{0};  ///< run ids [training_runs, training_runs + validation_runs)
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
