#pragma once
/// Campaign statistics with confidence intervals, event probabilities with exact
/// (Clopper-Pearson) intervals, and the requirement gate. All reductions run in run-id order.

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

struct CampaignStats {
  long runs{0};
  std::map<std::string, long> statuses;
  std::vector<MetricStat> metrics;
  std::vector<EventStat> events;  ///< each class as the followers' figure, the leader's apart
  std::vector<EventBreakdown> breakdown;  ///< classes with events, by every dimension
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
