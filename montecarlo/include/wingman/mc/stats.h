#pragma once
/// Campaign statistics with confidence intervals, event probabilities with exact
/// (Clopper-Pearson) intervals, and the requirement gate. All reductions run in run-id order.

#include <limits>
#include <map>
#include <string>
#include <vector>

#include "wingman/mc/campaign.h"
#include "wingman/mc/record.h"

namespace wingman::mc {

struct QuantileStat {
  double p{0};                    ///< 0.01, 0.05, ...
  double value{0};                ///< linear interpolation between order statistics (type 7)
  double lower95{0}, upper95{0};  ///< distribution-free interval from binomial ranks
};

/// The metrics whose value is "never" for a run that did not do the thing they time (a time
/// to formation of a run that did not reach every shape it was ordered): such a run counts
/// as beyond every bound (+inf), never as left out (IsCensored).
inline constexpr const char* kCensoredMetrics[] = {
    "time_to_formation_max_s", "time_to_formation_mean_s"};  // and ShapeTimeMetric's
[[nodiscard]] bool IsCensored(const std::string& metric);
/// The statistic of the time to one shape: "time_to_formation_s[vic]" (censored: a run ordered
/// the shape and did not reach it is never), one per shape name a campaign ordered after t = 0.
[[nodiscard]] std::string ShapeTimeMetric(const std::string& shape);

struct MetricStat {
  std::string name;
  long n{0};      ///< runs with status ok and a value, the `never` ones included
  long never{0};  ///< of them, runs whose value is "never" (+inf; a censored metric's)
  /// mean, sd and their interval: of the n - never finite values (a requirement on them fails
  /// when never > 0); min of them; max is +inf when never > 0; the quantiles are of all n.
  double mean{0}, sd{0}, min{0}, max{0};
  double mean_lower95{0}, mean_upper95{0};  ///< Student t
  std::vector<QuantileStat> quantiles;      ///< 1, 5, 50, 90, 95, 99 %; +inf for the never ones
};

/// How many runs had at least one event of a class that the selector takes.
struct EventStat {
  std::string name;      ///< the class (collision, nfz_incursion, ...) or failed
  std::string selector;  ///< EventSelector::Text() of the effective selector
  long events{0}, n{0};  ///< runs with such an event, runs it could happen in
  long count{0};         ///< the events themselves (a run can have several)
  double probability{0}, lower95{0}, upper95{0};  ///< Clopper-Pearson, exact
  [[nodiscard]] std::string Label() const {
    return selector.empty() ? name : name + " | " + selector;
  }
};

/// One class broken down along one dimension (who, pair, phase, while), a row per value.
struct EventBreakdown {
  std::string name;
  std::string by;
  std::vector<EventStat> rows;
};

/// A rate ratio and its exact 95 % interval (ExposureRateRatio); NaN where it is undefined.
struct RateRatio {
  double value{std::numeric_limits<double>::quiet_NaN()};
  double lower95{std::numeric_limits<double>::quiet_NaN()};
  double upper95{std::numeric_limits<double>::quiet_NaN()};
};

/// The rate of `events_with` events in `exposure_with` of exposure over the rate of the other
/// `events - events_with` in the other `exposure - exposure_with`, with its exact two-sided
/// 95 % interval conditional on the events' total (Clopper-Pearson on the share with). +inf
/// where no event is without (the upper bound where all could be); NaN when there is no event,
/// or no exposure with or no exposure without.
[[nodiscard]] RateRatio ExposureRateRatio(long events_with, long events, double exposure_with,
                                          double exposure);

/// One circumstance or phase of one class, against its exposure (docs/MONTECARLO.md, "Why,
/// against exposure").
struct ExposureStat {
  std::string circumstance;  ///< ExposedName
  long events{0};            ///< the class's events that had it at their start
  double exposure_s{0};      ///< the class's exposure during which it held (its unit, s)
  double event_share{0};     ///< events / the class's events
  double exposure_share{0};  ///< exposure_s / the class's exposure
  RateRatio ratio;           ///< events per exposure with it over without it
  /// Held for at least kBackgroundShare of the exposure: what is left without it is a sliver
  /// too particular to compare with (the first tick of every run, before any data is a tick
  /// old, for a link with latency), so it is never a driver.
  [[nodiscard]] bool Background() const;
  /// Its interval above 1 (a driver: more events than its exposure explains) and not
  /// background; or its interval below 1 (fewer).
  [[nodiscard]] bool Driver() const { return ratio.lower95 > 1 && !Background(); }
  [[nodiscard]] bool Below() const { return ratio.upper95 < 1; }
};
/// The share of the exposure from which a circumstance is background (ExposureStat).
inline constexpr double kBackgroundShare = 0.99;
inline bool ExposureStat::Background() const { return exposure_share >= kBackgroundShare; }

/// A class with events, its circumstances and phases against the exposure of what has its
/// events: pairs (pair-seconds), the followers (follower-seconds: the classes whose leader's
/// events are apart) or every aircraft (aircraft-seconds).
struct ClassExposure {
  std::string name;      ///< the class
  std::string unit;      ///< pair_s, follower_s, aircraft_s
  long events{0};        ///< the class's events (the followers' for the followers' classes)
  double exposure_s{0};  ///< the flight time of every pair, follower or aircraft
  std::vector<ExposureStat> rows;  ///< every Exposed, in its order
};

struct CampaignStats {
  long runs{0};
  std::map<std::string, long> statuses;
  std::vector<MetricStat> metrics;
  std::vector<EventStat> events;  ///< each class as the followers' figure, the leader's apart
  std::vector<EventBreakdown> breakdown;  ///< classes with events, by every dimension
  std::vector<ClassExposure> exposure;    ///< the same classes, against their exposure
  std::vector<EventStat> selected;        ///< what the requirements select
};

/// The selector as it applies: `who` defaults to the class's (the followers for no-fly
/// entries, obstacle contacts and stalls).
[[nodiscard]] EventSelector Effective(const EventClass& c, EventSelector s);
/// True when the event is of the class and the selector takes it.
[[nodiscard]] bool Matches(const EventClass& c, const EventSelector& s, const EventRow& e);

/// Exact two-sided 95 % Clopper-Pearson interval of k events in n trials (k = 0 included).
void ClopperPearson(long k, long n, double* lower, double* upper);

/// `requirements` name the selections to compute besides the standard ones.
[[nodiscard]] CampaignStats ComputeStats(const std::vector<RunRecord>& rows,
                                         const std::vector<Requirement>& requirements = {});

struct GateResult {
  Requirement requirement;
  bool known{false};  ///< the metric and statistic exist
  double value{0};
  bool pass{false};
  std::string text;  ///< "P(collision) upper 95 % = 0.0003 <= 0.001: pass"
};
[[nodiscard]] std::vector<GateResult> EvaluateRequirements(const CampaignStats& s,
                                                           const std::vector<Requirement>& reqs);
[[nodiscard]] std::string JUnitXml(const std::string& campaign, const std::vector<GateResult>& g);

}  // namespace wingman::mc
