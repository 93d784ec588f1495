#pragma once
/// `wingman estimate` (docs/ANALYSIS.md, "wingman estimate"): the probability of a campaign's
/// event with its coefficient of variation and a 95 % interval, by subset simulation on the
/// event's margin (Au & Beck 2001) or by crude sampling of the unit cube (Clopper-Pearson).

#include <cstdint>
#include <string>
#include <vector>

#include "wingman/mc/campaign.h"

namespace wingman::analysis {

struct EstimateOptions {
  std::string method{"subset"};  ///< subset or crude
  long runs{1000};               ///< subset: runs per level (N); crude: the runs
  std::uint64_t seed{1};         ///< of the points (the disturbances: the campaign's seed)
  double p0{0.1};                ///< subset: conditional probability of each level
  /// subset: the proposal's starting scale lambda: coordinate j's uniform proposal has half
  /// width sqrt(3) min(lambda sd_j, 1) (sd_j: the seeds' spread), lambda adapted per step
  /// towards an acceptance of 0.44 (Papaioannou et al. 2015)
  double proposal_scale{1.0};
  int max_levels{12};   ///< subset: levels beyond the first before giving up
  int threads{0};       ///< 0: OpenMP's default
  bool progress{true};  ///< a line on stderr per level (and every 5 s in one)
  std::string store;    ///< the PointFlyer store (created, or resumed)
};

/// One level of the subset chain: its N samples, conditional on the margin at or below the
/// level before's threshold (level 0: the campaign's distribution).
struct EstimateLevel {
  int level{0};
  double threshold{0};    ///< the next region's bound: the p0 quantile, or 0 (the event)
  double conditional{0};  ///< the share of the level's samples at or below `threshold`
  long samples{0};        ///< N
  long runs{0};           ///< runs flown for this level (the seeds are not flown again)
  long first_run{0};      ///< the run id of the level's first new run
  double acceptance{0};   ///< accepted / proposed moves in the chains (level 0: 1)
  double scale{0};        ///< the proposal's lambda at the level's end (level 0: 0)
  double gamma{0};        ///< Au & Beck's chain-correlation factor (level 0: 0)
  double cov{0};          ///< of `conditional`
};

struct EstimateResult {
  std::string method;
  std::string event;  ///< the requirement's selection, as a label
  double probability{0};
  double cov{0};  ///< coefficient of variation (inf when no run failed, crude)
  double lower95{0}, upper95{0};
  long runs{0};        ///< what the estimate cost: the runs it evaluated
  long failures{0};    ///< crude: runs with margin <= 0; subset: the last level's
  bool reached{true};  ///< subset: the chain reached the event within max_levels
  std::vector<EstimateLevel> levels;
  long flown{0}, reused{0};  ///< of `runs`: flown now, read back from the store
};

/// The margin the estimate samples: the requirement `q`'s (mc::Margin, <= 0 exactly when a run
/// violates it). Throws std::invalid_argument on bad options, mc::StoreError on a store of
/// other points, std::runtime_error when the margin does not decrease (a plateau).
[[nodiscard]] EstimateResult Estimate(const mc::CampaignSpec& c, const mc::Requirement& q,
                                      const EstimateOptions& o);

/// What fixes the points of an estimate (the store's meta design_options).
[[nodiscard]] std::string EstimateKey(const mc::Requirement& q, const EstimateOptions& o);

/// The requirement's selection as a short label: "collision", "separation_below_threshold
/// pair=leader-follower", "min_separation_m >= 5" (the store's key names it so).
[[nodiscard]] std::string RequirementLabel(const mc::Requirement& q);
/// What violates it, the event estimated: an event class's label, "min_separation_m <= 5".
[[nodiscard]] std::string EventLabel(const mc::Requirement& q);

/// The 95 % interval of a subset estimate: lognormal with the estimate's CoV,
/// P / k .. P k, k = exp(1.96 sqrt(log(1 + cov^2))).
void LognormalInterval(double p, double cov, double* lower, double* upper);

}  // namespace wingman::analysis
