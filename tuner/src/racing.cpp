// Racing: how a requirement stands on a batch of runs, and whether more runs could change
// that (docs/TUNING.md, "Constraints and racing").

#include <algorithm>
#include <cmath>

#include "wingman/simd.h"
#include "wingman/tune/tuner.h"

namespace wingman::tune {

namespace {

/// The statistic without its interval suffix, and whether it has a 95 % interval.
std::string BaseStat(const std::string& stat, bool* has_interval) {
  std::string base = stat;
  for (const char* suffix : {"_lower95", "_upper95"}) {
    const std::string x(suffix);
    if (base.size() > x.size() && base.compare(base.size() - x.size(), x.size(), x) == 0) {
      base.erase(base.size() - x.size());
    }
  }
  const bool quantile = base.size() > 1 && base[0] == 'p' &&
                        base.find_first_not_of("0123456789", 1) == std::string::npos;
  *has_interval = base == "probability" || base == "mean" || quantile;
  return base;
}

/// A normalised violation: probabilities as log10(value / bound) (a rate ten times the bound
/// is 1), other statistics relative to the bound; clamped to [-1, 10].
double Violation(const mc::Requirement& q, double value) {
  const bool probability = mc::IsProbability(q.metric);
  auto one = [&](double bound, double sign) {  // sign +1: value must stay below bound
    if (probability && bound > 0) return sign * math::Log10(std::max(value, 1e-6) / bound);
    return sign * (value - bound) / std::max(std::abs(bound), 1e-9);
  };
  double v = -1;
  if (q.max) v = std::max(v, one(*q.max, 1));
  if (q.min) v = std::max(v, one(*q.min, -1));
  return std::clamp(v, -1.0, 10.0);
}

}  // namespace

std::vector<ConstraintState> Judge(const std::vector<mc::Requirement>& reqs,
                                   const std::vector<mc::RunRecord>& records, bool last) {
  CheckArithmetic();  // Violation's log10
  const mc::CampaignStats stats = mc::ComputeStats(records, reqs);
  std::vector<mc::Requirement> optimistic = reqs, pessimistic = reqs;
  std::vector<bool> interval(reqs.size());
  for (std::size_t i = 0; i < reqs.size(); ++i) {
    bool has = false;
    const std::string base = BaseStat(reqs[i].stat, &has);
    interval[i] = has && (reqs[i].min.has_value() != reqs[i].max.has_value());
    if (!interval[i]) continue;
    const bool upper_bound = reqs[i].max.has_value();  // the value must stay below
    optimistic[i].stat = base + (upper_bound ? "_lower95" : "_upper95");
    pessimistic[i].stat = base + (upper_bound ? "_upper95" : "_lower95");
  }
  const auto actual = mc::EvaluateRequirements(stats, reqs);
  const auto best = mc::EvaluateRequirements(stats, optimistic);
  const auto worst = mc::EvaluateRequirements(stats, pessimistic);
  std::vector<ConstraintState> out(reqs.size());
  for (std::size_t i = 0; i < reqs.size(); ++i) {
    ConstraintState& c = out[i];
    const mc::Requirement& q = reqs[i];
    c.value = actual[i].known ? actual[i].value : std::nan("");
    c.violation = actual[i].known ? Violation(q, c.value) : 10.0;
    if (last) {
      c.verdict = actual[i].pass ? 1 : -1;
    } else if (interval[i]) {
      if (best[i].known && !best[i].pass) c.verdict = -1;
      if (worst[i].known && worst[i].pass && actual[i].pass) c.verdict = 1;
    } else if (actual[i].known && !actual[i].pass &&
               ((q.stat == "max" && q.max && !q.min) || (q.stat == "min" && q.min && !q.max))) {
      c.verdict = -1;  // a sample's extreme only gets more extreme with more runs
    }
  }
  return out;
}

}  // namespace wingman::tune
