#pragma once
/// wingman falsify (docs/ANALYSIS.md): a search of a campaign's unit cube for runs that
/// violate one requirement, by minimising its margin with CMA-ES (pagmo2) and IPOP restarts,
/// every evaluation a run of an ordinary store; the most likely distinct failures it found,
/// each written as a scenario file `wingman sim` flies; beside it, what the campaign's own
/// random runs needed to their first failure.

#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

#include "wingman/mc/campaign.h"
#include "wingman/mc/record.h"

namespace wingman::analysis {

/// Input the command refuses (exit 2): the message names the option or the campaign's line.
class FalsifyInputError : public std::invalid_argument {
 public:
  using std::invalid_argument::invalid_argument;
};

struct FalsifyOptions {
  int requirement{0};           ///< 1-based, in the campaign's `requirements:` order
  long budget{0};               ///< evaluations (runs) of the search, >= 1
  std::uint64_t seed{1};        ///< of the search (the campaign's seed keys the runs)
  std::string method{"cmaes"};  ///< cmaes (CMA-ES, IPOP restarts) or cem (cross-entropy)
  int top{5};                   ///< distinct failures returned, >= 1
  int threads{0};               ///< 0: OpenMP's default
  bool progress{true};          ///< a line on stderr per generation, at most every 2 s
  std::string out_dir;          ///< runs.db, baseline.db, failure-K.yaml, result.json
  std::string baseline_store;   ///< a store of the campaign's runs; empty: fly them
  bool fly_baseline{true};      ///< false: no baseline at all (tests)
};

/// One failure the search found: a run of DIR/runs.db.
struct Failure {
  long run{0};                 ///< its run id (= evaluation index)
  std::vector<double> point;   ///< in the unit cube
  double margin{0};            ///< <= 0
  double log_density{0};       ///< mc::DrawLogDensity of its point
  std::string signature;       ///< the violating events: "collision F1-F3", or the metric
  std::string dispersed_json;  ///< the values drawn
  std::string scenario_file;   ///< written for the top ones: failure-<rank>.yaml
};

/// One restart of the search.
struct Restart {
  int lambda{0};
  long first_run{0}, runs{0};
  int generations{0};
  double best_margin{0};
  long best_run{-1};
  std::string stop;  ///< why it ended: stagnation, converged, failure, budget
};

/// What random sampling of the campaign needed: its own runs 0, 1, ... in order.
struct Baseline {
  std::string source;                   ///< the store read or written
  long runs{0};                         ///< flown or read
  long failures{0};                     ///< of them violating the requirement
  long first_failure{0};                ///< runs to the first one (its run id + 1), 0: none
  double p{0}, p_lower{0}, p_upper{0};  ///< failures / runs, Clopper-Pearson 95 %
};

struct FalsifyResult {
  std::string requirement;  ///< its text: "collision probability_upper95 <= 0.001 (file:line)"
  long evaluations{0};
  long flown{0}, reused{0};  ///< evaluations flown now, read back from the store
  long first_failure{0};     ///< runs to the first failure (its run id + 1), 0: none
  long failures{0};          ///< evaluations that violate the requirement
  double best_margin{0};
  long best_run{-1};
  std::vector<Restart> restarts;
  std::vector<Failure> top;  ///< distinct, most likely first
  /// The median log density of the restarts' initial (uniform, so random) points: a typical
  /// run's, to read the failures' against.
  double typical_log_density{0};
  bool has_baseline{false};
  Baseline baseline;
};

/// The requirement option `n` names, or FalsifyInputError naming the campaign's requirements
/// (and the line of one whose margin is not defined per run).
[[nodiscard]] mc::Requirement FalsifyRequirement(const mc::CampaignSpec& c, int n);

/// Runs the search (resuming from DIR/runs.db), the baseline, writes the failures' scenario
/// files and DIR/result.json. Deterministic for (campaign, options but threads). Throws
/// FalsifyInputError on bad options, mc::StoreError on a store of other runs.
FalsifyResult Falsify(const mc::CampaignSpec& c, const FalsifyOptions& opt);

/// The signature of the events by which `r` violates `q` ("collision F1-F3"; a metric
/// requirement: the metric; a failed run: its status).
[[nodiscard]] std::string FailureSignature(const mc::Requirement& q, const ScenarioSpec& base,
                                           const mc::RunRecord& r);

/// Whether two failures are distinct: another signature, or points at least
/// kDistinctRms apart (root mean square of the coordinates' differences).
inline constexpr double kDistinctRms = 0.1;
[[nodiscard]] bool Distinct(const Failure& a, const Failure& b);

}  // namespace wingman::analysis
