#include "json_stats.h"

#include <cmath>

#include "json_out.h"

namespace wingman::cli {

nlohmann::json StatsJson(const mc::CampaignStats& s) {
  nlohmann::json metrics = nlohmann::json::object(), events = nlohmann::json::object();
  for (const mc::MetricStat& m : s.metrics) {
    nlohmann::json q = nlohmann::json::object();
    for (const mc::QuantileStat& x : m.quantiles) {
      q["p" + std::to_string(static_cast<int>(std::lround(x.p * 100)))] = {
          {"value", JsonNumber(x.value)},
          {"lower95", JsonNumber(x.lower95)},
          {"upper95", JsonNumber(x.upper95)}};
    }
    // A "never" (+inf) is JSON's null beside `never`, the number of such runs among n.
    metrics[m.name] = {{"n", m.n},
                       {"never", m.never},
                       {"mean", m.n > m.never ? JsonNumber(m.mean) : nullptr},
                       {"mean_lower95", m.n > m.never ? JsonNumber(m.mean_lower95) : nullptr},
                       {"mean_upper95", m.n > m.never ? JsonNumber(m.mean_upper95) : nullptr},
                       {"sd", m.n > m.never ? JsonNumber(m.sd) : nullptr},
                       {"min", m.n ? JsonNumber(m.min) : nullptr},
                       {"max", m.n ? JsonNumber(m.max) : nullptr},
                       {"quantiles", q}};
  }
  auto event = [](const mc::EventStat& e) {
    return nlohmann::json{{"class", e.name},
                          {"selector", e.selector},
                          {"events", e.events},
                          {"count", e.count},
                          {"n", e.n},
                          {"probability", e.probability},
                          {"lower95", e.lower95},
                          {"upper95", e.upper95}};
  };
  for (const mc::EventStat& e : s.events) events[e.Label()] = event(e);
  nlohmann::json breakdown = nlohmann::json::array();
  for (const mc::EventBreakdown& b : s.breakdown) {
    nlohmann::json rows = nlohmann::json::array();
    for (const mc::EventStat& e : b.rows) rows.push_back(event(e));
    breakdown.push_back({{"class", b.name}, {"by", b.by}, {"rows", rows}});
  }
  // A rate ratio's +inf (no event without the circumstance) is null beside "defined": true.
  nlohmann::json exposure = nlohmann::json::array();
  for (const mc::ClassExposure& x : s.exposure) {
    nlohmann::json rows = nlohmann::json::array();
    for (const mc::ExposureStat& e : x.rows) {
      rows.push_back({{"circumstance", e.circumstance},
                      {"events", e.events},
                      {"event_share", e.event_share},
                      {"exposure_s", e.exposure_s},
                      {"exposure_share", e.exposure_share},
                      {"defined", !std::isnan(e.ratio.value)},
                      {"rate_ratio", JsonNumber(e.ratio.value)},
                      {"lower95", JsonNumber(e.ratio.lower95)},
                      {"upper95", JsonNumber(e.ratio.upper95)},
                      {"background", e.Background()},
                      {"driver", e.Driver()},
                      {"below", e.Below()}});
    }
    exposure.push_back({{"class", x.name},
                        {"unit", x.unit},
                        {"events", x.events},
                        {"exposure_s", x.exposure_s},
                        {"rows", rows}});
  }
  return {{"runs", s.runs},   {"statuses", s.statuses}, {"metrics", metrics},
          {"events", events}, {"breakdown", breakdown}, {"exposure", exposure}};
}

nlohmann::json GateJson(const std::vector<mc::GateResult>& gate) {
  nlohmann::json out = nlohmann::json::array();
  for (const mc::GateResult& g : gate) {
    out.push_back({{"metric", g.requirement.metric},
                   {"stat", g.requirement.stat},
                   {"select", g.requirement.select.Text()},
                   {"min", g.requirement.min ? JsonNumber(*g.requirement.min) : nullptr},
                   {"max", g.requirement.max ? JsonNumber(*g.requirement.max) : nullptr},
                   {"known", g.known},
                   {"value", JsonNumber(g.value)},
                   {"pass", g.pass},
                   {"text", g.text}});
  }
  return out;
}

}  // namespace wingman::cli
