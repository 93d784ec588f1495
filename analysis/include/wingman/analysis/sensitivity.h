#pragma once
/// Variance-based (Sobol) sensitivity of one number per run over a campaign's inputs
/// (docs/ANALYSIS.md, "wingman sensitivity"): a Saltelli design over the groups of the unit
/// cube (UnitCubeOf) and the run's disturbances, flown into stores a killed command resumes
/// from, and OpenTURNS' first- and total-order estimators with 95 % intervals.

#include <cstdint>
#include <functional>
#include <stdexcept>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "wingman/mc/campaign.h"

namespace wingman::analysis {

/// One input of the design: a group of unit-cube coordinates moved together (grouped Sobol
/// indices), or the disturbances (size 0: the run id that keys the run's wind, noise and
/// dropout streams).
struct SobolInput {
  std::string name;
  int offset{0}, size{0};
  bool disturbance{false};
};

/// The inputs of a campaign: each group of UnitCubeOf in its order, then "disturbances".
[[nodiscard]] std::vector<SobolInput> SobolInputsOf(const mc::UnitCube& cube);

/// The Saltelli design of N base rows (Saltelli 2002, "Making best use of model evaluations to
/// compute sensitivity indices", Comput. Phys. Commun. 145; Saltelli et al. 2010, Comput.
/// Phys. Commun. 181): two independent matrices A and B of points of the unit cube, and for
/// each input i the matrix AB_i, A with input i's coordinates taken from B. Row j of A has
/// disturbance run a_j = j, of B b_j = N + j; row j of AB_i keeps A's run a_j unless input i
/// is the disturbances, where it takes B's b_j. The points are a pure function of (seed, N,
/// dims): coordinate k of row j is draw k of the Philox stream (seed, j, 0) for A, (seed, j, 1)
/// for B (plain Monte Carlo, the sampling OpenTURNS' asymptotic intervals assume).
struct SaltelliDesign {
  long n{0};
  int dims{0};
  std::vector<SobolInput> inputs;
  std::vector<std::vector<double>> a, b;  ///< n points each, dims coordinates in (0, 1)
  /// Row j of AB_i: A's point with input i's coordinates from B.
  [[nodiscard]] std::vector<double> Mixed(std::size_t i, long j) const;
  /// The run id keying the disturbances of row j of AB_i (a_j, or b_j for the disturbances).
  [[nodiscard]] long MixedRun(std::size_t i, long j) const;
  /// N (d + 2): what the design flies.
  [[nodiscard]] long Runs() const { return n * static_cast<long>(inputs.size() + 2); }
};
/// Throws std::invalid_argument when n < 2 or an input's coordinates lie outside [0, dims).
[[nodiscard]] SaltelliDesign MakeSaltelliDesign(long n, int dims, std::vector<SobolInput> inputs,
                                                std::uint64_t seed);

/// The estimators of OpenTURNS 1.20 (SobolIndicesAlgorithm), by their names in its docs:
/// Saltelli (2002, above), Jansen (1999, Comput. Phys. Commun. 117, 35), Martinez (2011, the
/// correlation form; Baudin et al. 2016, "Numerical stability of Sobol' indices estimation
/// formula"), Mauntz-Kucherenko (Sobol' et al. 2007, Reliab. Eng. Syst. Safe. 92, 957; the
/// first-order form of Saltelli et al. 2010, Table 2).
enum class SobolEstimator { kSaltelli, kJansen, kMartinez, kMauntzKucherenko };
[[nodiscard]] const char* EstimatorName(SobolEstimator e);
/// saltelli, jansen, martinez, mauntz-kucherenko; throws std::invalid_argument otherwise.
[[nodiscard]] SobolEstimator ParseEstimator(const std::string& name);

struct SobolOptions {
  /// The defaults, measured (docs/ANALYSIS.md, "Choosing the estimators"): the least error
  /// on Ishigami, and exactly 0 for an input the output does not read.
  SobolEstimator first{SobolEstimator::kMauntzKucherenko};  ///< for the first-order indices
  SobolEstimator total{SobolEstimator::kJansen};            ///< for the total-order indices
  double confidence{0.95};
  int bootstrap{0};       ///< resamples for bootstrap intervals; 0: the asymptotic (delta) ones
  std::uint64_t seed{1};  ///< OpenTURNS' generator for the bootstrap, set before each use
};

/// An input's indices with their intervals (at SobolOptions' confidence).
struct SobolIndex {
  std::string input;
  double first{0}, first_lower{0}, first_upper{0};
  double total{0}, total_lower{0}, total_upper{0};
};
/// Every estimator's indices, and the chosen ones.
struct SobolEstimate {
  std::vector<SobolIndex> indices;  ///< first from options.first, total from options.total
  std::vector<std::vector<SobolIndex>> by_estimator;  ///< in SobolEstimator's order
  double mean{0}, variance{0};                        ///< of the output over A and B
};

/// The indices of `y`, laid out as OpenTURNS reads a Saltelli design: A's n values, B's, then
/// AB_1's ... AB_d's (d = names.size()). Every value must be finite (a Sobol output is defined
/// for every row: std::invalid_argument otherwise), the output not constant. The input design
/// OpenTURNS is given is a placeholder of the right size and dimension: its estimators read
/// the outputs only (tested, SobolEstimator.TheInputDesignMattersOnlyByItsShape).
[[nodiscard]] SobolEstimate EstimateSobol(const std::vector<double>& y, long n,
                                          const std::vector<std::string>& names,
                                          const SobolOptions& options);

/// The outputs of `f` over the design in EstimateSobol's layout: f(point, disturbance run).
[[nodiscard]] std::vector<double> EvaluateDesign(
    const SaltelliDesign& d, const std::function<double(const std::vector<double>&, long)>& f);

/// What `wingman sensitivity` computes (cli/sensitivity_command.h).
struct SensitivityOptions {
  std::string out;          ///< the directory of runs.db, ab-<i>.db and result.json
  std::string metric;       ///< a metric column ...
  std::string requirement;  ///< ... or a requirement: its Margin (1-based index or event class)
  long n{0};                ///< base rows: the design flies n (d + 2) runs
  std::uint64_t seed{1};    ///< the design's points (SaltelliDesign)
  int threads{0};           ///< 0: OpenMP's default
  bool progress{true};
  SobolOptions sobol;
};

/// Thrown when the output is not a Sobol output: a run not ok, or no finite value, for some
/// row of the design (nothing is dropped: a row less breaks the design).
struct UndefinedOutput : std::runtime_error {
  using std::runtime_error::runtime_error;
};

/// Flies (or reads back) the design of `c` into o.out and returns result.json's content.
/// Throws std::invalid_argument on bad options (naming the option), UndefinedOutput, and the
/// store's errors (mc::StoreError, another design in o.out).
[[nodiscard]] nlohmann::json RunSensitivity(const mc::CampaignSpec& c, const SensitivityOptions& o);

}  // namespace wingman::analysis
