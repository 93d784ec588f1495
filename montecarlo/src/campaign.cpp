#include "wingman/mc/campaign.h"

#include "wingman/mc/record.h"

#include <algorithm>
#include <boost/math/special_functions/erf.hpp>
#include <charconv>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <limits>
#include <map>
#include <nlohmann/json.hpp>
#include <numbers>
#include <optional>
#include <sstream>
#include <stdexcept>

#include "wingman/config.h"
#include "wingman/detail/yaml_reader.h"
#include "wingman/random.h"
#include "wingman/scenario_keys.h"
#include "wingman/simd.h"

namespace wingman::mc {

using namespace detail;  // NOLINT: the strict reader

std::string Fnv1a64(const std::string& text) {
  std::uint64_t h = 1469598103934665603ULL;
  for (unsigned char c : text) {
    h ^= c;
    h *= 1099511628211ULL;
  }
  std::ostringstream o;
  o << std::hex;
  o.width(16);
  o.fill('0');
  o << h;
  return o.str();
}

namespace {

/// Where a value written into the scenario was given: an error in the run names it.
struct Source {
  std::string file;
  int line{0};
  std::string key;
};

/// Parses `a.b[2].c` into steps; throws, naming `at`, on a malformed path.
struct Step {
  std::string key;
  long index{-1};
};
std::vector<Step> ParsePath(const std::string& path, const Source& at) {
  auto fail = [&](const std::string& why) {
    throw ConfigError(at.file, at.line, at.key,
                      "expected a key path such as leader.north_m or schedule[1].time_s, got '" +
                          path + "': " + why);
  };
  std::vector<Step> steps;
  std::size_t i = 0;
  while (i < path.size()) {
    if (path[i] == '[') {
      if (steps.empty()) fail("it starts with an index");
      const std::size_t close = path.find(']', i);
      if (close == std::string::npos) fail("unclosed [");
      const std::string num = path.substr(i + 1, close - i - 1);
      long index = 0;
      const auto r = std::from_chars(num.data(), num.data() + num.size(), index);
      if (num.empty() || r.ptr != num.data() + num.size() || r.ec != std::errc()) {
        fail(r.ec == std::errc::result_out_of_range ? "index " + num + " is too large"
                                                    : "expected an index of digits in []");
      }
      steps.push_back({"", index});
      i = close + 1;
      continue;
    }
    if (!steps.empty()) {
      if (path[i] != '.') fail("expected '.' or '[' after '" + path.substr(0, i) + "'");
      ++i;
    }
    const std::size_t end = std::min(path.find_first_of(".[]", i), path.size());
    if (end == i) fail("an empty key at character " + std::to_string(i + 1));
    steps.push_back({path.substr(i, end - i), -1});
    i = end;
  }
  if (steps.empty()) fail("it is empty");
  return steps;
}

/// The path as the scenario's messages spell it (`a[007].b` -> `a[7].b`).
std::string Canonical(const std::vector<Step>& steps) {
  std::string out;
  for (const Step& s : steps) {
    out += s.index >= 0 ? "[" + std::to_string(s.index) + "]" : (out.empty() ? "" : ".") + s.key;
  }
  return out;
}

/// Whether key `a` is `b` or inside it (`leader.speed_mps` is inside `leader`).
bool Within(const std::string& a, const std::string& b) {
  return a.size() >= b.size() && a.compare(0, b.size(), b) == 0 &&
         (a.size() == b.size() || a[b.size()] == '.' || a[b.size()] == '[');
}

Range ReadRange(Map& m, const std::string& k, Range def, const detail::Range& allowed) {
  const auto v = m.OptVector(k, 2, allowed);
  if (!v) return def;
  if ((*v)[0] > (*v)[1]) m.Fail(m.node()[k], m.Key(k), "expected [min, max] with min <= max");
  return {(*v)[0], (*v)[1]};
}

void ReadCount(Map& m, int* lo, int* hi) {
  const auto v = m.OptVector("count", 2, {0, 1000});
  if (!v) m.Fail(m.node(), m.Key("count"), "missing; expected [min, max]");
  if ((*v)[0] > (*v)[1] || (*v)[0] != std::floor((*v)[0]) || (*v)[1] != std::floor((*v)[1])) {
    m.Fail(m.node()["count"], m.Key("count"), "expected [min, max] integers with min <= max");
  }
  *lo = static_cast<int>((*v)[0]);
  *hi = static_cast<int>((*v)[1]);
}

double NormalCdf(double x) { return 0.5 * math::Erfc(-x / std::sqrt(2.0)); }

/// Each component's parameters against its distribution (after broadcasting).
void CheckParameters(Map& m, const Dispersion& d) {
  for (std::size_t i = 0; i < d.p1.size(); ++i) {
    const double a = d.p1[i], b = d.p2[i];
    switch (d.dist) {
      case Distribution::kUniform:
        if (!(a <= b)) m.Fail(m.node(), m.Key("max"), "expected min <= max");
        break;
      case Distribution::kLogUniform:
        if (!(a > 0 && a <= b)) m.Fail(m.node(), m.Key("min"), "expected 0 < min <= max");
        break;
      case Distribution::kUniformInt:
        if (!(a <= b) || a != std::floor(a) || b != std::floor(b)) {
          m.Fail(m.node(), m.Key("max"), "expected integers min <= max");
        }
        break;
      case Distribution::kNormal:
        if (!(b >= 0)) m.Fail(m.node(), m.Key("sd"), "expected a non-negative sd");
        break;
      case Distribution::kTruncatedNormal:
        if (!(b > 0)) m.Fail(m.node(), m.Key("sd"), "expected a positive sd");
        if (!(d.lo[i] < d.hi[i])) m.Fail(m.node(), m.Key("max"), "expected min < max");
        {
          // Sampled by the inverse CDF: a window with no probability left in double precision
          // (far in a tail) has no quantiles to draw.
          const double mass = NormalCdf((d.hi[i] - a) / b) - NormalCdf((d.lo[i] - a) / b);
          if (!(mass >= 1e-9)) {
            m.Fail(m.node(), m.Key("min"),
                   "expected a window [min, max] holding at least 1e-9 of the probability of "
                   "normal(mean, sd), got " +
                       Num(mass) + " ([" + Num((d.lo[i] - a) / b) + ", " + Num((d.hi[i] - a) / b) +
                       "] sd from the mean)");
          }
        }
        break;
      case Distribution::kChoice:
        break;
    }
  }
}

Dispersion ReadDispersion(Map m) {
  Dispersion d;
  d.line = LineOf(m.node());
  d.origin = m.file() + ":" + std::to_string(d.line);
  const auto path = m.OptString("path");
  if (!path || path->empty())
    m.Fail(m.node(), m.Key("path"), "missing; expected a scenario key path");
  d.path = *path;
  (void)ParsePath(d.path, {m.file(), LineOf(m.node()["path"]), m.Key("path")});
  const std::string dist =
      m.Choice("dist", "",
               {"uniform", "normal", "truncated_normal", "log_uniform", "uniform_int", "choice"});
  if (dist.empty()) m.Fail(m.node(), m.Key("dist"), "missing; expected a distribution name");
  d.dist = dist == "uniform"            ? Distribution::kUniform
           : dist == "normal"           ? Distribution::kNormal
           : dist == "truncated_normal" ? Distribution::kTruncatedNormal
           : dist == "log_uniform"      ? Distribution::kLogUniform
           : dist == "uniform_int"      ? Distribution::kUniformInt
                                        : Distribution::kChoice;
  // Parameters are numbers or lists (one value per component of a vector target).
  auto params = [&](const std::string& k, bool required) -> std::vector<double> {
    const YAML::Node v = m.Raw(k);
    if (!v) {
      if (required) m.Fail(m.node(), m.Key(k), "missing; the " + dist + " distribution needs it");
      return {};
    }
    if (v.IsScalar()) return {m.ToNumber(v, m.Key(k), kAny)};
    if (!v.IsSequence() || v.size() == 0) {
      m.Fail(v, m.Key(k), "expected a number or a list of numbers, got " + Describe(v));
    }
    return m.Vector(v, m.Key(k), v.size(), kAny);
  };
  if (d.dist == Distribution::kChoice) {
    const YAML::Node v = m.Raw("values");
    if (!v || !v.IsSequence() || v.size() == 0) {
      m.Fail(v ? v : m.node(), m.Key("values"), "expected a non-empty list of values");
    }
    for (const auto& c : v) {
      YAML::Emitter e;
      e << YAML::Flow << c;
      d.choices.push_back(e.c_str());
    }
  } else {
    const bool normal = d.dist == Distribution::kNormal || d.dist == Distribution::kTruncatedNormal;
    d.p1 = params(normal ? "mean" : "min", true);
    d.p2 = params(normal ? "sd" : "max", true);
    if (d.dist == Distribution::kTruncatedNormal) {
      d.lo = params("min", true);
      d.hi = params("max", true);
    }
  }
  m.Finish();
  // Broadcast scalars over the longest list.
  std::size_t n = 1;
  for (const auto* v : {&d.p1, &d.p2, &d.lo, &d.hi}) n = std::max(n, v->size());
  for (auto* v : {&d.p1, &d.p2, &d.lo, &d.hi}) {
    if (v->empty()) continue;
    if (v->size() == 1) v->assign(n, (*v)[0]);
    if (v->size() != n) {
      m.Fail(m.node(), m.Key("path"), "parameter lists of different lengths");
    }
  }
  d.components = static_cast<int>(n);
  CheckParameters(m, d);
  return d;
}

bool IsContinuous(Distribution d) {
  return d == Distribution::kUniform || d == Distribution::kNormal ||
         d == Distribution::kTruncatedNormal || d == Distribution::kLogUniform;
}

double NormalQuantile(double u) { return std::sqrt(2.0) * boost::math::erf_inv(2.0 * u - 1.0); }

/// Maps u in (0, 1) through the inverse CDF of component i of a continuous dispersion.
double Transform(const Dispersion& d, int i, double u) {
  switch (d.dist) {
    case Distribution::kUniform:
      return d.p1[i] + (d.p2[i] - d.p1[i]) * u;
    case Distribution::kLogUniform:
      return math::Exp(math::Log(d.p1[i]) + (math::Log(d.p2[i]) - math::Log(d.p1[i])) * u);
    case Distribution::kNormal:
      return d.p2[i] == 0 ? d.p1[i] : d.p1[i] + d.p2[i] * NormalQuantile(u);
    case Distribution::kTruncatedNormal: {
      const double a = NormalCdf((d.lo[i] - d.p1[i]) / d.p2[i]);
      const double b = NormalCdf((d.hi[i] - d.p1[i]) / d.p2[i]);
      const double x = d.p1[i] + d.p2[i] * NormalQuantile(a + (b - a) * u);
      return std::clamp(x, d.lo[i], d.hi[i]);
    }
    default:
      return 0;
  }
}

/// Sets the node at `path` in `root` (creating missing mapping keys, never list entries).
void SetAt(YAML::Node root, const std::string& path, const YAML::Node& value,
           const Source& origin) {
  const std::vector<Step> steps = ParsePath(path, origin);
  YAML::Node cur = root;
  for (std::size_t k = 0; k < steps.size(); ++k) {
    const Step& s = steps[k];
    const bool last = k + 1 == steps.size();
    YAML::Node next;
    if (s.index >= 0) {
      if (!cur.IsSequence() || s.index >= static_cast<long>(cur.size())) {
        throw ConfigError(origin.file, origin.line, origin.key,
                          "'" + path + "': the scenario has no entry [" + std::to_string(s.index) +
                              "] there (" + (cur.IsSequence() ? std::to_string(cur.size()) : "no") +
                              " entries)");
      }
      next.reset(cur[static_cast<std::size_t>(s.index)]);
    } else {
      if (cur.IsDefined() && !cur.IsNull() && !cur.IsMap()) {
        throw ConfigError(origin.file, origin.line, origin.key,
                          "'" + path + "': '" + s.key + "' is not inside a mapping");
      }
      if (!cur[s.key]) cur[s.key] = last ? value : YAML::Node(YAML::NodeType::Map);
      next.reset(cur[s.key]);
    }
    if (last) {
      next = value;
      return;
    }
    cur.reset(next);
  }
}

/// The least and greatest value a number at `path` takes over the campaign's runs: an
/// override's (which follows the draws), a dispersion's support (a normal's central 99.99 %,
/// mean +- 3.89 sd: about one run in 10,000 draws beyond it), else the value of run 0.
std::pair<double, double> Bounds(const CampaignSpec& c, const std::string& path, double run0) {
  for (const Override& o : c.overrides) {
    if (o.path == path) return {run0, run0};
  }
  for (const Dispersion& d : c.dispersions) {
    if (d.path != path || d.components != 1) continue;
    switch (d.dist) {
      case Distribution::kUniform:
      case Distribution::kLogUniform:
      case Distribution::kUniformInt:
        return {d.p1[0], d.p2[0]};
      case Distribution::kTruncatedNormal:
        return {d.lo[0], d.hi[0]};
      case Distribution::kNormal:
        return {d.p1[0] - 3.89 * d.p2[0], d.p1[0] + 3.89 * d.p2[0]};
      case Distribution::kChoice:
        return {run0, run0};
    }
  }
  return {run0, run0};
}

/// The metrics a requirement on a time to formation bounds, and the shapes it times: every
/// shape ordered after the start (time_to_formation_max_s, _mean_s), or one by its name
/// (ShapeTimeMetric). Empty for other metrics.
std::optional<std::string> TimedShape(const std::string& metric) {
  if (metric == "time_to_formation_max_s" || metric == "time_to_formation_mean_s") return "";
  const std::string prefix = "time_to_formation_s[";
  if (metric.rfind(prefix, 0) == 0 && metric.size() > prefix.size() + 1 && metric.back() == ']') {
    return metric.substr(prefix.size(), metric.size() - prefix.size() - 1);
  }
  return std::nullopt;
}

/// A requirement's bound on a time to formation must be one a run can show: a shape ordered
/// at T whose window closes at E (the next order, or the run's end) is reached after at most
/// E - T - hold, so a larger time is never seen and a bound beyond it judges nothing but the
/// run's length. Checked over the campaign's draws: each order as late as its dispersion goes,
/// its window's end as early.
void CheckShowable(const Requirement& q, const CampaignSpec& c, const ScenarioSpec& run0,
                   const std::string& file, int line, const std::string& key) {
  const std::optional<std::string> shape = TimedShape(q.metric);
  const bool on_the_time_scale =
      q.stat == "max" || q.stat.rfind("mean", 0) == 0 || q.stat.rfind("p", 0) == 0;
  if (!shape || !q.max || !on_the_time_scale) {
    return;
  }
  struct Order {
    double nominal, latest, earliest;
    std::string name, place;
    bool may_be_any;  ///< its shape is drawn (or generated)
  };
  // The base scenario's orders (dispersion paths index its list), then the generated ones.
  std::vector<Order> orders;
  const YAML::Node scenario = LoadYaml(c.scenario_text, c.scenario_file);
  if (const YAML::Node sc = scenario["schedule"]; sc && sc.IsSequence()) {
    for (std::size_t i = 0; i < sc.size(); ++i) {
      const YAML::Node e = sc[i];
      if (!e.IsMap() || !e["shape"] || !e["time_s"] || !e["time_s"].IsScalar()) continue;
      const std::string path = "schedule[" + std::to_string(i) + "]";
      double nominal = e["time_s"].as<double>();
      for (const Override& o : c.overrides) {
        if (o.path == path + ".time_s") nominal = o.value;
      }
      const auto [lo, hi] = Bounds(c, path + ".time_s", nominal);
      const YAML::Node shape_node = e["shape"];
      std::string name = shape_node.IsScalar() ? shape_node.Scalar() : "";
      for (const char* k : {"name", "label"}) {  // a label is the name the metrics report
        if (shape_node.IsMap() && shape_node[k] && shape_node[k].IsScalar()) {
          name = shape_node[k].Scalar();
        }
      }
      bool drawn = false;
      for (const Dispersion& d : c.dispersions) drawn |= d.path == path + ".shape";
      orders.push_back({nominal, hi, lo, name, path, drawn});
    }
  }
  std::stable_sort(orders.begin(), orders.end(),
                   [](const Order& a, const Order& b) { return a.nominal < b.nominal; });
  if (c.shapes) {
    orders.push_back({c.shapes->time_s.max, c.shapes->time_s.max, c.shapes->time_s.min, "",
                      "generators.shapes", true});
  }
  const double end = Bounds(c, "duration_s", run0.duration_s).first;
  const double hold = run0.metrics.formation_hold_s;
  for (std::size_t k = 0; k < orders.size(); ++k) {
    const Order& o = orders[k];
    if (!shape->empty() && !o.may_be_any && o.name != *shape) continue;
    double closes = end;
    for (std::size_t j = k + 1; j < orders.size(); ++j)
      closes = std::min(closes, orders[j].earliest);
    const double longest = closes - o.latest - hold;
    if (*q.max <= longest) continue;
    std::ostringstream why;
    why << q.metric << " " << q.stat << " <= " << Num(*q.max)
        << " s cannot be shown by these runs: the shape of " << o.place
        << (o.name.empty() ? "" : " ('" + o.name + "')") << " may be ordered as late as "
        << Num(o.latest) << " s and its window may close at " << Num(closes) << " s ("
        << (closes == end ? "the run's end" : "the next order") << "), so a time to formation over "
        << Num(std::max(longest, 0.0)) << " s (the window less the " << Num(hold)
        << " s hold) is never seen, only 'never'; "
        << (closes == end ? "lengthen the run (duration_s >= " : "order the next shape later (>= ")
        << Num(closes + *q.max - longest)
        << " s) or bound the time at <= " << Num(std::max(longest, 0.0)) << " s";
    throw ConfigError(file, line, key + ".max", why.str());
  }
}

/// A requirement names a statistic that exists: a metric column, an event class or a share
/// of runs, or a shape's time (ShapeTimeMetric); a statistic of its kind.
void CheckRequirementNames(const Requirement& q, const std::string& file, int line,
                           const std::string& key) {
  const bool probability = IsProbability(q.metric);
  const bool metric = MetricIndex(q.metric) < kMetricColumns.size() || TimedShape(q.metric);
  if (!probability && !metric) {
    std::string names;
    for (const char* m : kMetricColumns) names += std::string(names.empty() ? "" : ", ") + m;
    for (const EventClass& ec : kEventClasses) names += std::string(", ") + ec.metric;
    for (const char* r : kRunShares) names += std::string(", ") + r;
    throw ConfigError(file, line, key + ".metric",
                      "expected a metric, an event class or a share of runs (" + names +
                          ", or time_to_formation_s[SHAPE]), got '" + q.metric + "'");
  }
  std::vector<std::string> stats;
  if (probability) {
    stats = {"probability", "probability_lower95", "probability_upper95"};
  } else {
    stats = {"mean", "mean_lower95", "mean_upper95", "sd", "min", "max"};
    for (const char* p : {"p1", "p5", "p50", "p90", "p95", "p99"}) {
      for (const char* s : {"", "_lower95", "_upper95"}) stats.push_back(std::string(p) + s);
    }
  }
  if (std::find(stats.begin(), stats.end(), q.stat) != stats.end()) return;
  std::string list;
  for (const std::string& s : stats) list += (list.empty() ? "" : ", ") + s;
  throw ConfigError(file, line, key + ".stat",
                    "expected a statistic of " +
                        std::string(probability ? "a probability" : "a metric") + " (" + list +
                        "), got '" + q.stat + "'");
}

/// A selector must be able to match something in this campaign: what it names exists in the
/// scenario (aircraft, pairs, obstacles, zones) and the phase or circumstance can happen.
/// The checks of one requirement's selector against run 0's scenario and the campaign's
/// generators (CheckSelector), by field.
class SelectorCheck {
 public:
  SelectorCheck(const EventClass& event_class, const EventSelector& selector,
                const CampaignSpec& campaign, const ScenarioSpec& run0, const std::string& file,
                int line, const std::string& key)
      : ec(event_class), sel(selector), c(campaign), s(run0), file_(file), line_(line), key_(key) {
    // Object names: the scenario's, and those the obstacle generator may add.
    for (const Obstacle& o : s.world.obstacles) obstacles.insert(o.name);
    for (const NoFlyZone& z : s.world.no_fly_zones) zones.insert(z.name);
    if (c.obstacles) {
      for (int k = 0; k < c.obstacles->count_max; ++k) {
        obstacles.insert("obstacles[" + std::to_string(s.world.obstacles.size() + k) + "]");
      }
    }
  }
  /// `who` and `pair`.
  void Aircraft() const {
    const std::string aircraft_list = "leader, F1 ... F" + std::to_string(s.followers);
    if (!sel.who.empty() && sel.who != "leader" && sel.who != "followers" && sel.who != "any" &&
        aircraft(sel.who) < 0) {
      fail("who", "expected leader, followers, any or one of " + aircraft_list + ", got '" +
                      sel.who + "'");
    }
    if (sel.who == "leader" && std::string(ec.metric) == "stalled") {
      fail("who", "the leader never stalls: stall detection watches the followers' slots");
    }
    if (!sel.pair.empty()) {
      if (!ec.pair) fail("pair", std::string(ec.metric) + " is an aircraft's event, not a pair's");
      if (sel.pair != "leader-follower" && sel.pair != "follower-follower" && sel.pair != "any") {
        const auto dash = sel.pair.find('-');
        const int a = dash == std::string::npos ? -1 : aircraft(sel.pair.substr(0, dash));
        const int b = dash == std::string::npos ? -1 : aircraft(sel.pair.substr(dash + 1));
        if (a < 0 || b < 0 || a == b) {
          fail("pair", "expected leader-follower, follower-follower, any or two of " +
                           aircraft_list + " joined by '-', got '" + sel.pair + "'");
        }
      }
      if (sel.pair == "follower-follower" && s.followers < 2) {
        fail("pair", "the scenario has fewer than two followers");
      }
    }
  }
  /// The class against the scenario's objects, and `object`.
  void Objects() const {
    const std::string metric = ec.metric;
    if (metric == "nfz_incursion" && zones.empty()) {
      fail("metric", "the scenario has no no-fly zone");
    }
    if (metric == "obstacle_contact" && obstacles.empty()) {
      fail("metric", "the scenario has no obstacle and the campaign generates none");
    }
    if (!sel.object.empty()) {
      const bool zone_class = metric == "nfz_incursion";
      if (!zone_class && metric != "obstacle_contact") {
        fail("object", "only nfz_incursion and obstacle_contact events have an object");
      }
      const std::set<std::string>& names = zone_class ? zones : obstacles;
      if (!names.count(sel.object)) {
        std::string known;
        for (const std::string& n : names) known += (known.empty() ? "" : ", ") + n;
        fail("object", "no " + std::string(zone_class ? "no-fly zone" : "obstacle") +
                           " is named '" + sel.object + "' (known: " + known + ")");
      }
    }
  }
  /// `phase`.
  void Phase() const {
    if (!sel.phase.empty()) {
      const std::string ph = sel.phase.substr(0, sel.phase.find(':'));
      static const std::set<std::string> phases = {"join_up", "steady", "leader_turn",
                                                   "shape_change", "avoidance"};
      if (!phases.count(ph) || (ph != "avoidance" && ph != sel.phase)) {
        fail("phase",
             "expected join_up, steady, leader_turn, shape_change, avoidance or "
             "avoidance:NAME, got '" +
                 sel.phase + "'");
      }
      if (ph == "avoidance") {
        if (s.law != FormationLaw::kApf) {
          fail("phase", "the PID law avoids nothing: there is no avoidance phase");
        }
        if (obstacles.empty() && zones.empty()) fail("phase", "nothing to avoid in this scenario");
        if (sel.phase.size() > ph.size()) {
          const std::string name = sel.phase.substr(ph.size() + 1);
          if (!obstacles.count(name) && !zones.count(name)) {
            fail("phase", "no obstacle or zone is named '" + name + "'");
          }
        }
      }
      if (ph == "shape_change") {
        bool any = c.shapes && c.shapes->count_max > 0;
        for (const ScheduleEntry& e : s.schedule) any = any || e.shape.has_value();
        if (!any) fail("phase", "no shape change is scheduled or generated");
      }
    }
  }
  /// `while`.
  void While() const {
    for (const std::string& w : sel.while_) {
      bool negated = false;
      const Circumstance* circ = FindCircumstance(w, &negated);
      if (!circ) {
        std::string words;
        for (const Circumstance& k : kCircumstances) {
          words += std::string(words.empty() ? "" : ", ") + k.name;
          if (k.negation) words += std::string(", ") + k.negation;
        }
        fail("while", "expected one of " + words + ", got '" + w + "'");
      }
      const std::string about = circ->about;
      if (about == "obstacle" &&
          (std::string(ec.kind) != "obstacle_contact" || s.law != FormationLaw::kApf)) {
        fail("while", "'" + w + "' splits the APF followers' obstacle contacts only");
      }
      if (about == "formation" && std::string(ec.kind) != "formation_unreached") {
        fail("while", "'" + w + "' is about a follower's missed shape: formation_unreached only");
      }
      if (about == "zone" && zones.empty()) {
        fail("while", "'" + w + "' is about no-fly zones and the scenario has none");
      }
      const Disturbances& d = s.disturbances;
      const bool pid_link = d.position_noise_m > 0 || d.latency_s > 0 || d.dropout_probability > 0;
      if ((about == "link" || about == "dropout") && s.law != FormationLaw::kApf && !pid_link) {
        fail("while", "'" + w +
                          "' is about the link; this PID scenario has an ideal one (no "
                          "noise, latency or dropouts)");
      }
      if (about == "dropout" && !negated && !(s.disturbances.dropout_probability > 0)) {
        fail("while", "no message is ever dropped: disturbances.dropout_probability is 0");
      }
    }
  }

 private:
  [[noreturn]] void fail(const std::string& k, const std::string& msg) const {
    throw ConfigError(file_, line_, key_ + "." + k,
                      msg + " (a selector that matches nothing is an error, not a pass)");
  }
  /// The aircraft of a label (leader, F1 ...), -1 for none of the scenario's.
  int aircraft(const std::string& label) const {
    if (label == "leader") return 0;
    if (label.size() > 1 && label[0] == 'F' &&
        label.find_first_not_of("0123456789", 1) == std::string::npos && label.size() < 6) {
      const int k = std::stoi(label.substr(1));
      if (k >= 1 && k <= s.followers) return k;
    }
    return -1;
  }
  const EventClass& ec;
  const EventSelector& sel;
  const CampaignSpec& c;
  const ScenarioSpec& s;
  const std::string& file_;
  int line_;
  const std::string& key_;
  std::set<std::string> obstacles, zones;
};

void CheckSelector(const EventClass& ec, const EventSelector& sel, const CampaignSpec& c,
                   const ScenarioSpec& s, const std::string& file, int line,
                   const std::string& key) {
  const SelectorCheck check(ec, sel, c, s, file, line, key);
  check.Aircraft();
  check.Objects();
  check.Phase();
  check.While();
}

Source OverrideSource(const Override& o) {
  return o.file.empty() ? Source{o.origin, 0, o.path} : Source{o.file, o.line, o.key};
}

/// `dispersions:`, each path dispersed once.
void ReadDispersions(Map& m, const YAML::Node& d, const std::string& file, CampaignSpec* out) {
  CampaignSpec& c = *out;
  if (!d.IsSequence()) m.Fail(d, "dispersions", "expected a list, got " + Describe(d));
  // Two dispersions of one key (or of a key and a mapping holding it): the later draw
  // would overwrite the earlier, whose value the record would still show.
  std::map<std::string, std::size_t> paths;
  for (std::size_t i = 0; i < d.size(); ++i) {
    const std::string key = "dispersions[" + std::to_string(i) + "]";
    c.dispersions.push_back(ReadDispersion(Map(file, d[i], key)));
    const std::string p =
        Canonical(ParsePath(c.dispersions.back().path, {file, LineOf(d[i]), key + ".path"}));
    for (const auto& [q, k] : paths) {
      if (Within(p, q) || Within(q, p)) {
        throw ConfigError(file, LineOf(d[i]["path"]), key + ".path",
                          "'" + c.dispersions.back().path + "' overlaps '" + q +
                              "', already dispersed by dispersions[" + std::to_string(k) +
                              "] (line " + std::to_string(c.dispersions[k].line) +
                              "): one draw would overwrite the other");
      }
    }
    paths.emplace(p, i);
  }
}

/// `generators:`: obstacles, shapes, manoeuvres.
void ReadGenerators(Map& g, CampaignSpec* out) {
  CampaignSpec& c = *out;
  if (auto o = g.Sub("obstacles")) {
    ObstacleGenerator x;
    x.line = LineOf(o->node());
    ReadCount(*o, &x.count_min, &x.count_max);
    x.north_m = ReadRange(*o, "north_m", {}, kPositionM);
    x.east_m = ReadRange(*o, "east_m", {}, kPositionM);
    x.altitude_m = ReadRange(*o, "altitude_m", {3048, 3048}, {0, 20000});
    x.radius_m = ReadRange(*o, "radius_m", x.radius_m, kPositive);
    x.tolerance_m = ReadRange(*o, "tolerance_m", x.tolerance_m, kPositive);
    x.moving_probability = o->Number("moving_probability", 0, {0, 1});
    x.speed_mps = ReadRange(*o, "speed_mps", x.speed_mps, kNonNegative);
    x.course_deg = ReadRange(*o, "course_deg", x.course_deg, {-360, 360});
    o->Finish();
    c.obstacles = x;
  }
  if (auto s = g.Sub("shapes")) {
    ShapeGenerator x;
    x.line = LineOf(s->node());
    ReadCount(*s, &x.count_min, &x.count_max);
    x.time_s = ReadRange(*s, "time_s", {}, kNonNegative);
    const YAML::Node names = s->Raw("names");
    if (!names || !names.IsSequence() || names.size() == 0) {
      s->Fail(names ? names : s->node(), s->Key("names"), "expected a non-empty list of shapes");
    }
    for (const auto& n : names) {
      FormationShape tmp;
      if (!n.IsScalar() || !MakeShape(n.Scalar(), 1, 1, &tmp)) {
        s->Fail(n, s->Key("names"), "expected built-in shape names, got " + Describe(n));
      }
      x.shapes.push_back(n.Scalar());
    }
    s->Finish();
    c.shapes = x;
  }
  if (auto mm = g.Sub("manoeuvres")) {
    ManoeuvreGenerator x;
    x.line = LineOf(mm->node());
    ReadCount(*mm, &x.count_min, &x.count_max);
    x.time_s = ReadRange(*mm, "time_s", {}, kNonNegative);
    x.heading_change_deg = ReadRange(*mm, "heading_change_deg", x.heading_change_deg, {-360, 360});
    x.vertical_speed_mps =
        ReadRange(*mm, "vertical_speed_mps", x.vertical_speed_mps, {-5.08, 5.08});
    mm->Finish();
    c.manoeuvres = x;
  }
  g.Finish();
}

/// `overrides:`, a number per scenario key.
void ReadOverrides(Map& m, const YAML::Node& ov, const std::string& file, CampaignSpec* out) {
  CampaignSpec& c = *out;
  if (!ov.IsMap()) {
    m.Fail(ov, "overrides", "expected a mapping of scenario keys to numbers, got " + Describe(ov));
  }
  std::set<std::string> seen;
  for (const auto& kv : ov) {
    const std::string key = kv.first.Scalar();
    if (!seen.insert(key).second) m.Fail(kv.first, "overrides." + key, "duplicate key");
    const double v = m.ToNumber(kv.second, "overrides." + key, kAny);
    const int line = LineOf(kv.second);
    (void)ParsePath(key, {file, line, "overrides." + key});
    c.overrides.push_back(
        {key, v, file + ":" + std::to_string(line), file, line, "overrides." + key, ""});
  }
}

/// A probability requirement's `estimate:` (docs/ANALYSIS.md).
Requirement::Estimate ReadEstimate(Map& r, Map& e, const Requirement& q) {
  const bool stat_ok = q.stat.rfind("probability", 0) == 0;
  if (!IsProbability(q.metric) || !stat_ok) {
    r.Fail(e.node(), r.Key("estimate"),
           "expected on a probability requirement (an event class or failed, stat "
           "probability, probability_lower95 or probability_upper95)");
  }
  Requirement::Estimate est;
  est.method = e.OptString("method").value_or("subset");
  if (est.method != "subset" && est.method != "crude") {
    e.Fail(e.Raw("method"), e.Key("method"), "expected subset or crude, got '" + est.method + "'");
  }
  const bool subset = est.method == "subset";
  const char* key = subset ? "runs_per_level" : "runs";
  est.runs = e.Int(key, subset ? 1000 : 100000, subset ? 100 : 1, 100'000'000);
  if (subset && est.runs % 10 != 0) {
    e.Fail(e.Raw(key), e.Key(key),
           "expected a multiple of 10 (p0 = 0.1 of the runs seed the chains)");
  }
  e.Finish();
  return est;
}

/// One entry of `requirements:`.
Requirement ReadRequirement(Map& r, const YAML::Node& node, const std::string& file) {
  Requirement q;
  q.origin = file + ":" + std::to_string(LineOf(node));
  q.metric = r.OptString("metric").value_or("");
  q.stat = r.OptString("stat").value_or("");
  if (q.metric.empty()) r.Fail(node, r.Key("metric"), "missing; expected a metric or event");
  if (q.stat.empty()) r.Fail(node, r.Key("stat"), "missing; expected a statistic");
  q.min = r.OptNumber("min", kAny);
  q.max = r.OptNumber("max", kAny);
  if (!q.min && !q.max) r.Fail(node, r.Key("max"), "missing; give min, max or both");
  EventSelector& sel = q.select;
  sel.who = r.OptString("who").value_or("");
  sel.pair = r.OptString("pair").value_or("");
  sel.phase = r.OptString("phase").value_or("");
  sel.object = r.OptString("object").value_or("");
  if (const YAML::Node w = r.Raw("while")) {
    if (w.IsScalar()) {
      sel.while_.push_back(w.Scalar());
    } else if (w.IsSequence()) {
      for (const auto& x : w) {
        if (!x.IsScalar()) r.Fail(x, r.Key("while"), "expected circumstance names");
        sel.while_.push_back(x.Scalar());
      }
    } else {
      r.Fail(w, r.Key("while"), "expected a circumstance or a list of them");
    }
  }
  if (!sel.empty() && !FindEventClass(q.metric)) {
    r.Fail(node, r.Key("metric"),
           "'" + q.metric +
               "' is not an event class; who, pair, phase, object and while select events "
               "of collision, separation_below_threshold, nfz_incursion, obstacle_contact, "
               "stalled, envelope_exit or non_finite");
  }
  if (auto e = r.Sub("estimate")) q.estimate = ReadEstimate(r, *e, q);
  r.Finish();
  return q;
}

/// `test_faults:` (TestFaults).
void ReadTestFaults(Map& f, TestFaults* faults) {
  auto ids = [&](const std::string& k, std::set<long>* out) {
    if (auto v = f.Raw(k)) {
      if (!v.IsSequence()) f.Fail(v, f.Key(k), "expected a list of run ids");
      for (const auto& x : v) out->insert(static_cast<long>(f.ToNumber(x, f.Key(k), {0, 1e12})));
    }
  };
  ids("throw", &faults->throw_runs);
  ids("nan", &faults->nan_runs);
  ids("hang", &faults->hang_runs);
  ids("crash", &faults->crash_runs);
  f.Finish();
}

/// Generated schedule entries must fall inside the run (run 0 may not draw the last time; a
/// dispersed duration is left to each run).
void CheckGeneratedTimes(const CampaignSpec& c, const YAML::Node& root, const std::string& file,
                         const ScenarioSpec& run0) {
  bool duration_dispersed = false;
  for (const Dispersion& d : c.dispersions) duration_dispersed |= d.path == "duration_s";
  for (const char* g : {"shapes", "manoeuvres"}) {
    if (duration_dispersed) break;
    const Range* t = g[0] == 's' ? (c.shapes ? &c.shapes->time_s : nullptr)
                                 : (c.manoeuvres ? &c.manoeuvres->time_s : nullptr);
    if (t && t->max > run0.duration_s) {
      const YAML::Node at = root["generators"][g]["time_s"];
      throw ConfigError(file, LineOf(at ? at : root["generators"][g]),
                        std::string("generators.") + g + ".time_s",
                        "expected times within the scenario's duration_s (" + Num(run0.duration_s) +
                            " s in run 0), got up to " + Num(t->max));
    }
  }
}

}  // namespace

CampaignSpec ParseCampaign(const std::string& text, const std::string& file,
                           const std::string& scenario_file, const std::string& scenario_text) {
  CheckArithmetic();  // the dispersions' bounds and the first run call SLEEF
  const YAML::Node root = LoadYaml(text, file);
  if (!root || !root.IsMap()) throw ConfigError(file, 0, "", "expected a mapping");
  RefuseOtherKind(root, file, "a campaign");
  Map m(file, root, "");
  CampaignSpec c;
  c.file = file;
  c.text = text;
  c.name = m.OptName("name").value_or(std::filesystem::path(file).stem().string());
  (void)m.OptString("description");
  const auto scen = m.OptString("scenario");
  if (!scen) m.Fail(root, "scenario", "missing; expected the path of a scenario file");
  c.scenario_file = scenario_file;
  c.scenario_text = scenario_text;
  c.runs = m.Int("runs", 0, 1, 100'000'000);
  if (c.runs == 0) m.Fail(root, "runs", "missing; expected an integer in [1, 100000000]");
  const double seed = m.Required("seed", {0, 9.007199254740992e15});
  if (seed != std::floor(seed)) m.Fail(root["seed"], "seed", "expected a non-negative integer");
  c.seed = static_cast<std::uint64_t>(seed);
  c.latin_hypercube = m.Choice("sampling", "random", {"random", "latin_hypercube"}) != "random";
  if (const YAML::Node d = m.Raw("dispersions")) ReadDispersions(m, d, file, &c);
  if (auto g = m.Sub("generators")) ReadGenerators(*g, &c);
  if (const YAML::Node d = m.Raw("disturbances")) {
    if (!d.IsMap()) m.Fail(d, "disturbances", "expected a mapping, got " + Describe(d));
    YAML::Emitter e;
    e << d;
    c.disturbances_yaml = e.c_str();
    c.disturbance_lines.emplace_back("disturbances", LineOf(d));
    for (const auto& kv : d) {
      if (kv.first.IsScalar()) {
        c.disturbance_lines.emplace_back("disturbances." + kv.first.Scalar(), LineOf(kv.first));
      }
    }
  }
  if (const YAML::Node ov = m.Raw("overrides")) ReadOverrides(m, ov, file, &c);
  std::vector<int> selector_lines;
  if (const YAML::Node rq = m.Raw("requirements")) {
    if (!rq.IsSequence()) m.Fail(rq, "requirements", "expected a list, got " + Describe(rq));
    for (std::size_t i = 0; i < rq.size(); ++i) {
      Map r(file, rq[i], "requirements[" + std::to_string(i) + "]");
      c.requirements.push_back(ReadRequirement(r, rq[i], file));
      selector_lines.push_back(LineOf(rq[i]));
    }
  }
  if (auto st = m.Sub("statistics")) {
    c.separation_threshold_m = st->OptNumber("separation_threshold_m", kPositive);
    st->Finish();
  }
  if (auto b = m.Sub("budget")) {
    c.wall_budget_s = b->Number("wall_s_per_run", c.wall_budget_s, kPositive);
    c.max_steps = b->Int("max_steps", 0, 0, 2'000'000'000);
    b->Finish();
  }
  if (auto tf = m.Sub("test_faults")) ReadTestFaults(*tf, &c.faults);
  m.Finish();
  if (c.latin_hypercube) {
    // One permutation of the run ids per continuous component, held in memory (4 bytes each).
    constexpr double kMaxStrata = 1 << 25;
    double components = 0;
    for (const Dispersion& d : c.dispersions) components += IsContinuous(d.dist) ? d.components : 0;
    if (components * static_cast<double>(c.runs) > kMaxStrata) {
      m.Fail(root["sampling"], "sampling",
             "latin_hypercube keeps runs x continuous components = " + Num(components) + " x " +
                 std::to_string(c.runs) + " strata in memory, more than " + Num(kMaxStrata) +
                 "; use sampling: random or fewer runs");
    }
  }
  c.hash = Fnv1a64(c.text + '\0' + c.scenario_text);
  // Every dispersion path must fit the scenario: sample run 0 now, so that a mistake is a
  // located error at load time rather than thousands of failed runs.
  // (SampleRun's errors name the campaign's line that set the key.)
  const ScenarioSpec run0 = SampleRun(c, MakeLatinHypercube(c), 0).scenario;
  CheckGeneratedTimes(c, root, file, run0);
  for (std::size_t i = 0; i < c.requirements.size(); ++i) {
    const Requirement& q = c.requirements[i];
    const std::string key = "requirements[" + std::to_string(i) + "]";
    CheckRequirementNames(q, file, selector_lines[i], key);
    if (const EventClass* ec = FindEventClass(q.metric)) {
      CheckSelector(*ec, q.select, c, run0, file, selector_lines[i], key);
    }
    CheckShowable(q, c, run0, file, selector_lines[i], key);
  }
  return c;
}

const EventClass* FindEventClass(const std::string& metric) {
  for (const EventClass& ec : kEventClasses) {
    if (metric == ec.metric) return &ec;
  }
  return nullptr;
}

bool IsProbability(const std::string& metric) {
  return FindEventClass(metric) || std::any_of(std::begin(kRunShares), std::end(kRunShares),
                                               [&](const char* name) { return metric == name; });
}

std::string EventSelector::Text() const {
  std::string t;
  auto add = [&](const char* k, const std::string& v) {
    if (!v.empty()) t += (t.empty() ? "" : " ") + std::string(k) + "=" + v;
  };
  add("who", who);
  add("pair", pair);
  add("phase", phase);
  add("object", object);
  for (const std::string& w : while_) add("while", w);
  return t;
}

CampaignSpec LoadCampaign(const std::string& path) {
  const std::string text = ReadConfigText(path, path, 0, "");
  // The scenario path is relative to the campaign file.
  const YAML::Node root = LoadYaml(text, path);
  RefuseOtherKind(root, path, "a campaign");
  if (!root.IsMap() || !root["scenario"] || !root["scenario"].IsScalar()) {
    throw ConfigError(path, root.IsMap() ? LineOf(root) : 0, "scenario",
                      "missing; expected the path of a scenario file");
  }
  std::filesystem::path scen(root["scenario"].Scalar());
  if (scen.is_relative()) scen = std::filesystem::path(path).parent_path() / scen;
  const std::string scenario_text =
      ReadConfigText(scen.string(), path, LineOf(root["scenario"]), "scenario");
  if (const std::string kind = KindOfText(scenario_text); !kind.empty() && kind != "a scenario") {
    throw ConfigError(
        path, LineOf(root["scenario"]), "scenario",
        "'" + scen.string() + "' is " + kind + " file, not a scenario (" + KindHint(kind) + ")");
  }
  return ParseCampaign(text, path, scen.lexically_normal().string(), scenario_text);
}

LatinHypercube MakeLatinHypercube(const CampaignSpec& c) {
  LatinHypercube l;
  if (!c.latin_hypercube) return l;
  std::uint64_t dim = 0;
  for (const Dispersion& d : c.dispersions) {
    if (!IsContinuous(d.dist)) continue;
    for (int i = 0; i < d.components; ++i, ++dim) {
      std::vector<std::uint32_t> p(static_cast<std::size_t>(c.runs));
      for (std::size_t k = 0; k < p.size(); ++k) p[k] = static_cast<std::uint32_t>(k);
      RandomStream r(c.seed, dim, kStreamLatinHypercube);  // campaign-level: keyed by dimension
      for (std::size_t k = p.size(); k > 1; --k) {
        const std::size_t j = static_cast<std::size_t>(r.Uniform() * static_cast<double>(k));
        std::swap(p[k - 1], p[std::min(j, k - 1)]);
      }
      l.strata.push_back(std::move(p));
    }
  }
  return l;
}

namespace {

/// The campaign's YAML texts parsed once per thread (never shared between threads or runs):
/// the trees a BaseScenario, or a run on the tree route, clones. Cloned nodes carry no line
/// marks: an error in a sampled run names its file, run and key.
struct ParsedTexts {
  std::string scenario_text, disturbances_yaml;
  std::vector<std::vector<std::string>> choice_texts;
  YAML::Node scenario, disturbances;
  std::vector<std::vector<YAML::Node>> choices;
  std::uint64_t generation{0};  ///< which parse of the thread's these are (BaseCache)
};

/// A deep copy in which every alias is a node of its own (YAML::Clone keeps aliases shared).
YAML::Node Expanded(const YAML::Node& n) {
  if (n.IsMap()) {
    YAML::Node out(YAML::NodeType::Map);
    for (const auto& kv : n) out[Expanded(kv.first)] = Expanded(kv.second);
    return out;
  }
  if (n.IsSequence()) {
    YAML::Node out(YAML::NodeType::Sequence);
    for (const auto& x : n) out.push_back(Expanded(x));
    return out;
  }
  if (n.IsScalar()) {
    YAML::Node out(n.Scalar());
    if (!n.Tag().empty() && n.Tag() != "?" && n.Tag() != "!") out.SetTag(n.Tag());
    return out;
  }
  return YAML::Node(n.Type());
}

const ParsedTexts& Parsed(const CampaignSpec& c) {
  thread_local ParsedTexts p;
  const bool same = p.scenario && p.scenario_text == c.scenario_text &&
                    p.disturbances_yaml == c.disturbances_yaml &&
                    p.choice_texts.size() == c.dispersions.size() && [&] {
                      for (std::size_t i = 0; i < c.dispersions.size(); ++i) {
                        if (p.choice_texts[i] != c.dispersions[i].choices) return false;
                      }
                      return true;
                    }();
  if (!same) {
    // Field by field: assigning over a node would keep the old tree alive in the new one's
    // memory (reset rebinds the handle).
    ++p.generation;
    p.choice_texts.clear();
    p.choices.clear();
    p.scenario.reset();
    p.disturbances.reset();
    p.scenario_text.clear();  // set once all is parsed: a parse that throws parses again
    p.disturbances_yaml.clear();
    // Aliases expanded into distinct nodes: a dispersion or override written through one
    // alias must not change the other places it stands for.
    p.scenario.reset(Expanded(LoadYaml(c.scenario_text, c.scenario_file)));
    if (!c.disturbances_yaml.empty()) p.disturbances.reset(LoadYaml(c.disturbances_yaml, c.file));
    for (const Dispersion& d : c.dispersions) {
      p.choice_texts.push_back(d.choices);
      std::vector<YAML::Node> nodes;
      for (const std::string& t : d.choices) nodes.push_back(Expanded(LoadYaml(t, d.origin)));
      p.choices.push_back(std::move(nodes));
    }
    p.scenario_text = c.scenario_text;
    p.disturbances_yaml = c.disturbances_yaml;
  }
  return p;
}

/// Where SampleRun writes: each dispersion's path, then the campaign's overrides', then the
/// call's, with what each writes (a dispersion's components, or a choice's); and whether
/// generators append to the tree.
bool Generates(const CampaignSpec& c) { return c.obstacles || c.shapes || c.manoeuvres; }

std::string WritesOf(const CampaignSpec& c, const std::vector<Override>& overrides) {
  std::string key = Generates(c) ? "generators\n" : "";
  for (const Dispersion& d : c.dispersions) {
    key +=
        d.path + '\n' + std::to_string(d.dist == Distribution::kChoice ? 0 : d.components) + '\n';
  }
  for (const std::vector<Override>* list : {&c.overrides, &overrides}) {
    for (const Override& o : *list) key += o.path + "\n-\n";
  }
  return key;
}

}  // namespace

UnitCube UnitCubeOf(const CampaignSpec& c) {
  UnitCube cube;
  auto add = [&](std::string name, int size) {
    cube.groups.push_back({std::move(name), cube.dims, size});
    cube.dims += size;
  };
  for (const Dispersion& d : c.dispersions) {
    add(d.path, d.dist == Distribution::kChoice ? 1 : d.components);
  }
  if (c.obstacles) add("generators.obstacles", 1 + kObstacleCoordinates * c.obstacles->count_max);
  if (c.shapes) add("generators.shapes", 1 + kShapeCoordinates * c.shapes->count_max);
  if (c.manoeuvres) {
    add("generators.manoeuvres", 1 + kManoeuvreCoordinates * c.manoeuvres->count_max);
  }
  return cube;
}

std::vector<double> UnitOf(const std::string& dispersed_json) {
  std::vector<double> u;
  const nlohmann::json j = nlohmann::json::parse(dispersed_json, nullptr, false);
  if (j.is_object() && j.contains("unit") && j["unit"].is_array()) {
    for (const auto& x : j["unit"]) u.push_back(x.is_number() ? x.get<double>() : -1.0);
  }
  return u;
}

namespace {

/// A thread's base scenario for a campaign's writes and one pick of its choices (and of a
/// call's text overrides): the scenario tree with those whole subtrees written into it, read
/// once (ReadScenarioNode), and each numeric write's key resolved against that tree into a
/// setter of the typed scenario (ResolveScenarioKey). Runs that pick the same then copy the
/// read scenario and set their numbers on it, without YAML. `typed` is false when some write
/// cannot be set so (a key the table lacks, one inside a written subtree or under the
/// campaign's disturbances, or a tree that does not read): such runs take the tree route.
struct BaseScenario {
  bool typed{false};
  ScenarioSpec spec;
  std::vector<ScenarioKey> keys;  ///< per numeric write, in the writes' order
  double leader_heading_deg{0};   ///< the tree's, where the manoeuvre generator turns from
};

/// One write of a run into its scenario, in order: a dispersion's numbers or choice, then the
/// campaign's overrides, then the call's.
struct Write {
  const std::string* path;
  std::size_t dispersion;  ///< its index, or kOverride
  const Override* override_of{nullptr};
  std::array<double, 3> v{};
  int components{1};
  const YAML::Node* choice{nullptr};  ///< a choice's pick: a whole subtree
  const std::string* text{nullptr};   ///< an override's text (a call's): a whole subtree
  [[nodiscard]] bool subtree() const { return choice || text; }
};
constexpr std::size_t kOverride = static_cast<std::size_t>(-1);

/// The thread's base scenarios of one campaign and set of writes, by pick.
struct BaseCache {
  std::uint64_t generation{0};  ///< of the ParsedTexts they were read from
  std::string writes;           ///< WritesOf the runs they serve
  std::map<std::vector<std::string>, BaseScenario> by_pick;
};

/// The list a generator appends to at `key` of `parent` (`path` names it): the scenario's own,
/// or a new one when it has none (or null). Anything else there (an override that wrote a
/// number, say) is a config error, which SampleRun attributes to whoever wrote the key.
YAML::Node ListToAppend(YAML::Node parent, const char* key, const std::string& path,
                        const std::string& where, const char* generator) {
  if (parent && !parent.IsMap() && !parent.IsNull()) {
    throw ConfigError(where, 0, path.substr(0, path.rfind('.')),
                      std::string("expected a mapping (the ") + generator +
                          " writes into it), got " + Describe(parent));
  }
  if (!parent || !parent[key]) return YAML::Node(YAML::NodeType::Sequence);
  YAML::Node list = parent[key];
  if (!list.IsSequence() && !list.IsNull()) {
    throw ConfigError(where, 0, path,
                      std::string("expected a list (the ") + generator + " appends to it), got " +
                          Describe(list));
  }
  return list;
}

/// The leader's heading in `tree` (0 without one), where the manoeuvre generator turns from.
double LeaderHeadingDeg(const YAML::Node& tree, const std::string& where) {
  double heading = 0.0;
  if (tree["leader"] && tree["leader"].IsMap() && tree["leader"]["heading_deg"]) {
    const YAML::Node h = tree["leader"]["heading_deg"];
    if (!h.IsScalar() || !YAML::convert<double>::decode(h, heading)) {
      throw ConfigError(
          where, 0, "leader.heading_deg",
          "expected a number (the manoeuvre generator turns from it), got " + Describe(h));
    }
  }
  return heading;
}

/// The generators' entries written into a scenario tree, as the parser then reads them.
class TreeSink {
 public:
  TreeSink(YAML::Node& tree, const std::string& where) : tree_(tree), where_(where) {}
  std::size_t BeginObstacles() {
    obstacles_.reset(
        ListToAppend(tree_["world"], "obstacles", "world.obstacles", where_, "obstacle generator"));
    return obstacles_.size();
  }
  void Obstacle(double north, double east, double alt, double radius, double tol,
                const std::optional<Vec3>& velocity) {
    YAML::Node ob;
    ob["north_m"] = north;
    ob["east_m"] = east;
    ob["altitude_m"] = alt;
    ob["radius_m"] = radius;
    ob["tolerance_m"] = tol;
    if (velocity) {
      YAML::Node v;
      for (int i = 0; i < 3; ++i) v.push_back((*velocity)[i]);
      ob["velocity_ned_mps"] = v;
    }
    obstacles_.push_back(ob);
  }
  void EndObstacles() { tree_["world"]["obstacles"] = obstacles_; }
  std::size_t BeginSchedule() {
    schedule_.reset(ListToAppend(tree_, "schedule", "schedule", where_, "schedule generator"));
    return schedule_.size();
  }
  void Shape(double t, const std::string& name) {
    YAML::Node e;
    e["time_s"] = t;
    e["shape"] = name;
    schedule_.push_back(e);
  }
  void Heading(double t, double heading, double vs) {
    YAML::Node e;
    e["time_s"] = t;
    e["mode"] = "heading_variable_altitude";
    e["heading_deg"] = heading;
    e["vertical_speed_mps"] = vs;
    schedule_.push_back(e);
  }
  void EndSchedule() { tree_["schedule"] = schedule_; }

 private:
  YAML::Node& tree_;
  const std::string& where_;
  YAML::Node obstacles_, schedule_;
};

/// The generators' entries appended to the typed scenario, checked as the parser would.
class TypedSink {
 public:
  TypedSink(ScenarioSpec& s, const std::string& where) : s_(s), where_(where) {}
  std::size_t BeginObstacles() { return s_.world.obstacles.size(); }
  void Obstacle(double north, double east, double alt, double radius, double tol,
                const std::optional<Vec3>& velocity) {
    AppendObstacle(s_, north, east, alt, radius, tol, velocity, where_);
  }
  void EndObstacles() {}
  std::size_t BeginSchedule() { return s_.schedule.size(); }
  void Shape(double t, const std::string& name) { AppendShapeEntry(s_, t, name, where_); }
  void Heading(double t, double heading, double vs) {
    AppendHeadingEntry(s_, t, heading, vs, where_);
  }
  void EndSchedule() {}

 private:
  ScenarioSpec& s_;
  const std::string& where_;
};

/// Where a generator's entries went (list key, first index, count, the generator's line and
/// key), for errors at their origin.
struct Generated {
  std::string list;
  std::size_t first, count;
  int line;
  const char* key;
};

/// One run's sampling (SampleRun): the draws, in the file's order, then the overrides; then
/// either the typed route (the thread's base scenario for the run's picks, the numbers set on
/// a copy of it, the generators appended, one check of the result) or the tree route (every
/// write into a clone of the scenario tree, the generators, the parse).
class RunSampler {
 public:
  RunSampler(const CampaignSpec& campaign, const LatinHypercube& strata, long run_id,
             const std::vector<Override>& call_overrides, std::span<const double> point)
      : c(campaign),
        lhs(strata),
        run(run_id),
        overrides(call_overrides),
        unit(point),
        at_point(!unit.empty()),
        where(c.scenario_file + " (run " + std::to_string(run) + ")"),
        parsed(Parsed(c)) {
    if (at_point) {
      const int dims = UnitCubeOf(c).dims;
      if (static_cast<int>(unit.size()) != dims) {
        throw std::invalid_argument("a point of " + std::to_string(unit.size()) +
                                    " coordinates for a campaign of " + std::to_string(dims));
      }
      for (double u : unit) {
        if (!(u > 0.0 && u < 1.0)) throw std::invalid_argument("a coordinate outside (0, 1)");
      }
    }
  }

  /// Each dispersion's draw, in the file's order.
  void Dispersions() {
    for (std::size_t di = 0; di < c.dispersions.size(); ++di) {
      const Dispersion& d = c.dispersions[di];
      RandomStream stream(c.seed, static_cast<std::uint64_t>(run), kStreamDispersionBase + di);
      auto uniform = [&] { return at_point ? unit[at++] : stream.Uniform(); };
      auto uniform_open = [&] { return at_point ? unit[at++] : stream.UniformOpen(); };
      Write w{&d.path, di};
      if (d.dist == Distribution::kChoice) {
        const std::size_t k =
            std::min(d.choices.size() - 1, static_cast<std::size_t>(uniform() * d.choices.size()));
        drawn[d.path] = d.choices[k];
        w.choice = &parsed.choices[di][k];
        writes.push_back(w);
        continue;
      }
      w.components = d.components;
      for (int i = 0; i < d.components; ++i) {
        double x;
        if (d.dist == Distribution::kUniformInt) {
          const double span = d.p2[i] - d.p1[i] + 1;
          x = d.p1[i] + std::min(span - 1, std::floor(uniform() * span));
        } else {
          double u = uniform_open();
          if (c.latin_hypercube && !at_point) {
            u = (lhs.strata[dim][static_cast<std::size_t>(run)] + u) / static_cast<double>(c.runs);
            ++dim;
          }
          x = Transform(d, i, u);
        }
        w.v[static_cast<std::size_t>(i)] = x;
      }
      if (d.components == 1) {
        drawn[d.path] = w.v[0];
      } else {
        drawn[d.path] = std::vector<double>(w.v.begin(), w.v.begin() + d.components);
      }
      writes.push_back(w);
    }
  }

  /// The campaign's overrides, then the call's: they replace the draws of their keys and come
  /// before the generators, which build on the scenario (a generated manoeuvre turns from the
  /// leader's heading).
  void Overrides() {
    for (const std::vector<Override>* list : {&c.overrides, &overrides}) {
      for (const Override& o : *list) {
        Write w{&o.path, kOverride, &o};
        w.v[0] = o.value;
        if (!o.text.empty()) w.text = &o.text;
        writes.push_back(w);
      }
    }
  }

  /// The scenario of the writes and generators; an error of a key the campaign (or a tuning
  /// job) wrote is reported at the line that wrote it. `tree_out`, when given, takes the tree
  /// route and receives a copy of the sampled tree.
  SampledRun Finish(YAML::Node* tree_out) {
    SampledRun out;
    try {
      const BaseScenario* base = tree_out ? nullptr : &Base();
      out.typed = base && base->typed;
      out.scenario = out.typed ? Typed(*base) : Tree(tree_out);
    } catch (const ConfigError& e) {
      Attribute(e);
    }
    if (c.separation_threshold_m) {
      out.scenario.metrics.separation_distance_m = *c.separation_threshold_m;
    }
    out.scenario.random_seed = c.seed;
    out.scenario.random_run = static_cast<std::uint64_t>(run);
    if (at_point) drawn["unit"] = std::vector<double>(unit.begin(), unit.end());
    out.dispersed_json = drawn.dump();
    return out;
  }

 private:
  Source SourceOf(const Write& w) const {
    if (w.dispersion == kOverride) return OverrideSource(*w.override_of);
    return {c.file, c.dispersions[w.dispersion].line,
            "dispersions[" + std::to_string(w.dispersion) + "].path"};
  }

  /// Writes `w` into `tree`: a number, a list of them, a chosen subtree or a text.
  void Put(YAML::Node& tree, const Write& w) const {
    YAML::Node value;
    if (w.choice) {
      value = YAML::Clone(*w.choice);
    } else if (w.text) {
      value = YAML::Node(*w.text);
    } else if (w.components == 1) {
      value = YAML::Node(NumberText(w.v[0]));
    } else {
      for (int i = 0; i < w.components; ++i) {
        value.push_back(YAML::Node(NumberText(w.v[static_cast<std::size_t>(i)])));
      }
    }
    SetAt(tree, *w.path, value, SourceOf(w));
  }

  /// The tree route: every write into a clone of the scenario tree, the generators, the
  /// campaign's disturbances, the parse.
  ScenarioSpec Tree(YAML::Node* tree_out) {
    YAML::Node tree = YAML::Clone(parsed.scenario);
    for (const Write& w : writes) Put(tree, w);
    if (c.manoeuvres) heading_deg = LeaderHeadingDeg(tree, where);
    TreeSink sink(tree, where);
    Generators(sink);
    if (!c.disturbances_yaml.empty()) tree["disturbances"] = YAML::Clone(parsed.disturbances);
    if (tree_out) *tree_out = YAML::Clone(tree);
    return ParseScenarioNode(tree, where);
  }

  /// The typed route: the numbers set on a copy of the base scenario, the generators
  /// appended, one check of the result.
  ScenarioSpec Typed(const BaseScenario& base) {
    ScenarioSpec s = base.spec;
    std::vector<KeyWrite> set;
    heading_deg = base.leader_heading_deg;
    std::size_t k = 0;
    for (const Write& w : writes) {
      if (w.subtree()) continue;
      const ScenarioKey& key = base.keys[k++];
      set.push_back({&key, w.v});
      if (key.key == "leader.heading_deg") heading_deg = w.v[0];
    }
    SetScenarioKeys(s, set);
    TypedSink sink(s, where);
    Generators(sink);
    FinishScenarioKeys(s, set, where);
    SortSchedule(s);
    return s;
  }

  /// The thread's base scenario for this run's picks (BaseScenario).
  const BaseScenario& Base() {
    thread_local BaseCache cache;
    const std::string signature = WritesOf(c, overrides);
    if (cache.generation != parsed.generation || cache.writes != signature) {
      cache.generation = parsed.generation;
      cache.writes = signature;
      cache.by_pick.clear();
    }
    std::vector<std::string> pick;
    for (const Write& w : writes) {
      if (w.choice) pick.push_back(std::to_string(w.choice - parsed.choices[w.dispersion].data()));
      if (w.text) pick.push_back(*w.text);
    }
    const auto found = cache.by_pick.find(pick);
    if (found != cache.by_pick.end()) return found->second;
    if (cache.by_pick.size() >= 64) cache.by_pick.clear();  // texts of many calls: stay small
    return cache.by_pick[pick] = ReadBase();
  }

  /// Reads the base scenario of this run's picks (BaseScenario); any failure leaves it to the
  /// tree route, which reports it.
  BaseScenario ReadBase() const {
    BaseScenario b;
    const bool own_disturbances = !c.disturbances_yaml.empty();
    try {
      YAML::Node tree = YAML::Clone(parsed.scenario);
      std::vector<std::string> subtrees;
      for (const Write& w : writes) {
        if (!w.subtree()) continue;
        Put(tree, w);
        subtrees.push_back(Canonical(ParsePath(*w.path, SourceOf(w))));
      }
      if (own_disturbances) tree["disturbances"] = YAML::Clone(parsed.disturbances);
      for (const Write& w : writes) {
        if (w.subtree()) continue;
        const std::string path = Canonical(ParsePath(*w.path, SourceOf(w)));
        for (const std::string& o : subtrees) {
          if (Within(path, o) || Within(o, path)) return b;
        }
        if (own_disturbances && Within(path, "disturbances")) return b;
        std::optional<ScenarioKey> key = ResolveScenarioKey(tree, path, w.components);
        if (!key) return b;
        b.keys.push_back(std::move(*key));
      }
      b.leader_heading_deg = LeaderHeadingDeg(tree, where);  // the base serves any generator
      b.spec = ReadScenarioNode(tree, where);
    } catch (const ConfigError&) {
      return BaseScenario{};
    }
    b.typed = true;
    return b;
  }

  template <typename Sink>
  void Generators(Sink& sink) {
    RandomStream g(c.seed, static_cast<std::uint64_t>(run), kStreamGenerators);
    // From the stream, one draw after the other; at a point, from each generator's block of
    // coordinates: its count, then a fixed number per entry (an entry's unused ones skipped).
    auto next = [&] { return at_point ? unit[at++] : g.Uniform(); };
    std::size_t block = at;
    auto entry = [&](int k, int per) {
      if (at_point) at = block + 1 + static_cast<std::size_t>(k * per);
    };
    auto end_block = [&](int max, int per) {
      block += 1 + static_cast<std::size_t>(max * per);
      at = block;
    };
    auto in = [&](const Range& rg) { return rg.min + (rg.max - rg.min) * next(); };
    auto count = [&](int lo, int hi) {
      return lo + std::min(hi - lo, static_cast<int>(next() * (hi - lo + 1)));
    };
    if (c.obstacles) {
      const ObstacleGenerator& o = *c.obstacles;
      const int n = count(o.count_min, o.count_max);
      const std::size_t first = sink.BeginObstacles();
      nlohmann::json made = nlohmann::json::array();
      generated.push_back(
          {"world.obstacles", first, static_cast<std::size_t>(n), o.line, "generators.obstacles"});
      for (int k = 0; k < n; ++k) {
        entry(k, kObstacleCoordinates);
        const double north = in(o.north_m), east = in(o.east_m), alt = in(o.altitude_m);
        const double radius = in(o.radius_m), tol = in(o.tolerance_m);
        const bool moving = next() < o.moving_probability;
        const double speed = moving ? in(o.speed_mps) : 0.0, course = Deg(in(o.course_deg));
        std::optional<Vec3> velocity;
        if (moving) velocity = Vec3(speed * math::Cos(course), speed * math::Sin(course), 0.0);
        sink.Obstacle(north, east, alt, radius, tol, velocity);
        made.push_back({north, east, alt, radius, tol, speed, ToDeg(course)});
      }
      end_block(o.count_max, kObstacleCoordinates);
      sink.EndObstacles();
      drawn["generated_obstacles"] = made;
    }
    if (c.shapes || c.manoeuvres) {
      const std::size_t first = sink.BeginSchedule();
      std::size_t appended = 0;
      nlohmann::json made = nlohmann::json::array();
      if (c.shapes) {
        const int n = count(c.shapes->count_min, c.shapes->count_max);
        generated.push_back(
            {"schedule", first, static_cast<std::size_t>(n), c.shapes->line, "generators.shapes"});
        appended += static_cast<std::size_t>(n);
        for (int k = 0; k < n; ++k) {
          entry(k, kShapeCoordinates);
          const double t = in(c.shapes->time_s);
          const std::string& name =
              c.shapes
                  ->shapes[std::min(c.shapes->shapes.size() - 1,
                                    static_cast<std::size_t>(next() * c.shapes->shapes.size()))];
          sink.Shape(t, name);
          made.push_back({{"time_s", t}, {"shape", name}});
        }
        end_block(c.shapes->count_max, kShapeCoordinates);
      }
      if (c.manoeuvres) {
        const int n = count(c.manoeuvres->count_min, c.manoeuvres->count_max);
        generated.push_back({"schedule", first + appended, static_cast<std::size_t>(n),
                             c.manoeuvres->line, "generators.manoeuvres"});
        double heading = heading_deg;
        for (int k = 0; k < n; ++k) {
          entry(k, kManoeuvreCoordinates);
          const double t = in(c.manoeuvres->time_s);
          heading += in(c.manoeuvres->heading_change_deg);
          heading = std::remainder(heading, 360.0);
          const double vs = in(c.manoeuvres->vertical_speed_mps);
          sink.Heading(t, heading, vs);
          made.push_back({{"time_s", t}, {"heading_deg", heading}, {"vertical_speed_mps", vs}});
        }
        end_block(c.manoeuvres->count_max, kManoeuvreCoordinates);
      }
      sink.EndSchedule();
      drawn["generated_schedule"] = made;
    }
  }

  /// Throws `e` again at the campaign's line that wrote its key, when one did.
  [[noreturn]] void Attribute(const ConfigError& e) const {
    // The scenario's key was written by the campaign (or a tuning job): name that line. The
    // last writer of the key wins, as it did in the tree.
    std::optional<Source> by;
    std::string set;
    bool drawn_entry = false;
    auto consider = [&](const std::string& path, const Source& src) {
      const std::string p = Canonical(ParsePath(path, src));
      if (Within(e.key(), p) || Within(p, e.key())) {
        by = src;
        set = p;
      }
    };
    for (std::size_t di = 0; di < c.dispersions.size(); ++di) {
      consider(c.dispersions[di].path,
               {c.file, c.dispersions[di].line, "dispersions[" + std::to_string(di) + "].path"});
    }
    for (const Override& o : c.overrides) consider(o.path, OverrideSource(o));
    for (const Override& o : overrides) consider(o.path, OverrideSource(o));
    // The campaign's disturbances replace the scenario's after every write.
    for (const auto& [key, line] : c.disturbance_lines) consider(key, {c.file, line, key});
    // An entry a generator appended: `schedule[i]...` with i among its entries.
    for (const Generated& g : generated) {
      const std::string& k = e.key();
      if (k.size() <= g.list.size() + 1 || k.compare(0, g.list.size(), g.list) != 0 ||
          k[g.list.size()] != '[') {
        continue;
      }
      const std::size_t i = std::strtoul(k.c_str() + g.list.size() + 1, nullptr, 10);
      if (i >= g.first && i < g.first + g.count) {
        by = Source{c.file, g.line, g.key};
        set = g.list + "[" + std::to_string(i) + "]";
        drawn_entry = true;
      }
    }
    if (!by) throw;
    throw ConfigError(by->file, by->line, by->key,
                      std::string("the scenario refuses the ") +
                          (drawn_entry ? "entry drawn at '" : "value set at '") + set + "': " +
                          e.file() + ": " + (e.key().empty() ? "" : e.key() + ": ") + e.message());
  }

  const CampaignSpec& c;
  const LatinHypercube& lhs;
  const long run;
  const std::vector<Override>& overrides;
  const std::span<const double> unit;
  const bool at_point;  ///< the draws read `unit`'s coordinates, the next at `at`
  std::size_t at{0};
  const std::string where;
  const ParsedTexts& parsed;
  std::vector<Write> writes;
  nlohmann::json drawn = nlohmann::json::object();
  std::size_t dim{0};     ///< the Latin hypercube's next dimension
  double heading_deg{0};  ///< where the manoeuvre generator turns from
  std::vector<Generated> generated;
};

/// SampleRun, keeping a copy of the sampled scenario's tree in `tree_out` when given.
SampledRun Sample(const CampaignSpec& c, const LatinHypercube& lhs, long run,
                  const std::vector<Override>& overrides, std::span<const double> unit,
                  YAML::Node* tree_out) {
  CheckArithmetic();  // the draws' transforms call SLEEF
  RunSampler sampler(c, lhs, run, overrides, unit);
  sampler.Dispersions();
  sampler.Overrides();
  return sampler.Finish(tree_out);
}

}  // namespace

SampledRun SampleRun(const CampaignSpec& c, const LatinHypercube& lhs, long run,
                     const std::vector<Override>& overrides, std::span<const double> unit) {
  return Sample(c, lhs, run, overrides, unit, nullptr);
}

std::string SampledScenarioYaml(const CampaignSpec& c, const LatinHypercube& lhs, long run,
                                const std::vector<Override>& overrides,
                                std::span<const double> unit) {
  YAML::Node tree;
  const SampledRun s = Sample(c, lhs, run, overrides, unit, &tree);
  // What SampleRun sets on the parsed scenario rather than in its tree.
  if (c.separation_threshold_m) {
    tree["metrics"]["separation_distance_m"] = NumberText(*c.separation_threshold_m);
  }
  YAML::Node key;
  key["seed"] = std::to_string(s.scenario.random_seed);
  key["run"] = std::to_string(s.scenario.random_run);
  tree["random"] = key;
  YAML::Emitter e;
  e << tree;
  return std::string(e.c_str()) + "\n";
}

double LogDensity(const Dispersion& d, int i, double x) {
  const double kLog2Pi = std::log(2.0 * std::numbers::pi);
  switch (d.dist) {
    case Distribution::kUniform:
      return d.p2[i] > d.p1[i] ? -std::log(d.p2[i] - d.p1[i]) : 0.0;
    case Distribution::kLogUniform:
      return d.p2[i] > d.p1[i] ? -std::log(x) - std::log(std::log(d.p2[i]) - std::log(d.p1[i]))
                               : 0.0;
    case Distribution::kNormal: {
      if (d.p2[i] == 0) return 0.0;  // a point mass
      const double z = (x - d.p1[i]) / d.p2[i];
      return -0.5 * z * z - std::log(d.p2[i]) - 0.5 * kLog2Pi;
    }
    case Distribution::kTruncatedNormal: {
      const double z = (x - d.p1[i]) / d.p2[i];
      const double mass =
          NormalCdf((d.hi[i] - d.p1[i]) / d.p2[i]) - NormalCdf((d.lo[i] - d.p1[i]) / d.p2[i]);
      return -0.5 * z * z - std::log(d.p2[i]) - 0.5 * kLog2Pi - std::log(mass);
    }
    case Distribution::kUniformInt:
      return -std::log(d.p2[i] - d.p1[i] + 1);
    case Distribution::kChoice:
      return -std::log(static_cast<double>(d.choices.size()));
  }
  return 0.0;
}

double DrawLogDensity(const CampaignSpec& c, std::span<const double> unit) {
  const UnitCube cube = UnitCubeOf(c);
  if (static_cast<int>(unit.size()) != cube.dims) {
    throw std::invalid_argument("a point of " + std::to_string(unit.size()) +
                                " coordinates for a campaign of " + std::to_string(cube.dims));
  }
  double sum = 0.0;
  std::size_t at = 0;
  for (const Dispersion& d : c.dispersions) {
    const int n = d.dist == Distribution::kChoice ? 1 : d.components;
    for (int i = 0; i < n; ++i, ++at) {
      const bool continuous =
          d.dist != Distribution::kChoice && d.dist != Distribution::kUniformInt;
      sum += LogDensity(d, i, continuous ? Transform(d, i, unit[at]) : 0.0);
    }
  }
  auto range = [](const Range& r) { return r.max > r.min ? -std::log(r.max - r.min) : 0.0; };
  // A generator's block: its count (a probability), then each drawn entry's values.
  auto count = [&](int lo, int hi) {
    const int k = lo + std::min(hi - lo, static_cast<int>(unit[at] * (hi - lo + 1)));
    sum -= std::log(hi - lo + 1.0);
    return k;
  };
  if (c.obstacles) {
    const ObstacleGenerator& o = *c.obstacles;
    const int n = count(o.count_min, o.count_max);
    for (int k = 0; k < n; ++k) {
      const double moving = unit[at + 1 + static_cast<std::size_t>(k * kObstacleCoordinates) + 5];
      sum += range(o.north_m) + range(o.east_m) + range(o.altitude_m) + range(o.radius_m) +
             range(o.tolerance_m) + range(o.course_deg);
      const double p = o.moving_probability;
      if (p > 0.0 && p < 1.0) sum += std::log(moving < p ? p : 1.0 - p);
      if (moving < p) sum += range(o.speed_mps);
    }
    at += 1 + static_cast<std::size_t>(kObstacleCoordinates * o.count_max);
  }
  if (c.shapes) {
    const int n = count(c.shapes->count_min, c.shapes->count_max);
    for (int k = 0; k < n; ++k) {
      sum += range(c.shapes->time_s) - std::log(static_cast<double>(c.shapes->shapes.size()));
    }
    at += 1 + static_cast<std::size_t>(kShapeCoordinates * c.shapes->count_max);
  }
  if (c.manoeuvres) {
    const int n = count(c.manoeuvres->count_min, c.manoeuvres->count_max);
    for (int k = 0; k < n; ++k) {
      sum += range(c.manoeuvres->time_s) + range(c.manoeuvres->heading_change_deg) +
             range(c.manoeuvres->vertical_speed_mps);
    }
  }
  return sum;
}

}  // namespace wingman::mc
