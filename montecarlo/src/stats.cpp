#include "wingman/mc/stats.h"

#include <algorithm>
#include <array>
#include <boost/math/distributions/binomial.hpp>
#include <boost/math/distributions/students_t.hpp>
#include <boost/math/special_functions/beta.hpp>
#include <cmath>
#include <iomanip>
#include <limits>
#include <map>
#include <set>
#include <sstream>

namespace wingman::mc {

void ClopperPearson(long k, long n, double* lower, double* upper) {
  if (n <= 0) {
    *lower = 0;
    *upper = 1;
    return;
  }
  const double a = 0.05;
  *lower = k == 0 ? 0.0
                  : boost::math::ibeta_inv(static_cast<double>(k), static_cast<double>(n - k + 1),
                                           a / 2);
  *upper = k == n ? 1.0
                  : boost::math::ibeta_inv(static_cast<double>(k + 1), static_cast<double>(n - k),
                                           1 - a / 2);
}

RateRatio ExposureRateRatio(long events_with, long events, double exposure_with, double exposure) {
  // Events with and without a circumstance as Poisson counts over their exposures T1, T0:
  // conditional on the total E, those with are binomial(E, pi), pi = R T1 / (R T1 + T0), so
  // that the rate ratio is R = pi / (1 - pi) * T0 / T1, and the exact interval of pi
  // (Clopper & Pearson 1934, Biometrika 26, 404-413) maps to R's. Przyborowski & Wilenski
  // (1940), Biometrika 31, 313-323; the interval of R's `rateratio.test` (Fay 2010, The R
  // Journal 2(1), 53-58).
  RateRatio r;
  const double without = exposure - exposure_with;
  if (events <= 0 || !(exposure_with > 0) || !(without > 0)) return r;
  const double odds_scale = without / exposure_with;
  auto ratio = [&](double pi) {
    return pi >= 1 ? std::numeric_limits<double>::infinity() : pi / (1 - pi) * odds_scale;
  };
  double lower = 0, upper = 1;
  ClopperPearson(events_with, events, &lower, &upper);
  r.value = ratio(static_cast<double>(events_with) / static_cast<double>(events));
  r.lower95 = ratio(lower);
  r.upper95 = ratio(upper);
  return r;
}

namespace {

constexpr double kNever = std::numeric_limits<double>::infinity();

/// Whether an event had `k` at its start (its flag, or its phase).
bool Had(const EventRow& e, Exposed k) {
  switch (k) {
    case Exposed::kLeaderInside:
      return e.leader_inside;
    case Exposed::kSlotInside:
      return e.slot_inside;
    case Exposed::kLinkStale:
      return e.link_stale;
    case Exposed::kLinkDropped:
      return e.link_dropped;
    case Exposed::kSaturated:
      return e.saturated;
    case Exposed::kLeaderTurning:
      return e.leader_turning;
    default:
      return e.phase == ExposedName(k);
  }
}

double Quantile(const std::vector<double>& sorted, double p) {
  const double h = (sorted.size() - 1) * p;
  const std::size_t lo = static_cast<std::size_t>(std::floor(h));
  const std::size_t hi = std::min(lo + 1, sorted.size() - 1);
  // Between a value and a "never" (+inf) the quantile is never, at a value it is the value
  // (the interpolation alone would give inf * 0 = NaN there).
  if (h == static_cast<double>(lo) || sorted[lo] == sorted[hi]) return sorted[lo];
  if (std::isinf(sorted[hi])) return sorted[hi];
  return sorted[lo] + (h - lo) * (sorted[hi] - sorted[lo]);
}

QuantileStat QuantileWithInterval(const std::vector<double>& sorted, double p) {
  QuantileStat q;
  q.p = p;
  q.value = Quantile(sorted, p);
  const long n = static_cast<long>(sorted.size());
  // Ranks l, u (1-based) with P(X_(l) <= x_p <= X_(u)) >= 95 %: binomial quantiles.
  const boost::math::binomial_distribution<> b(static_cast<double>(n), p);
  long l = static_cast<long>(boost::math::quantile(b, 0.025));
  long u = static_cast<long>(boost::math::quantile(boost::math::complement(b, 0.025))) + 1;
  l = std::clamp(l, 1L, n);
  u = std::clamp(u, 1L, n);
  q.lower95 = sorted[static_cast<std::size_t>(l - 1)];
  q.upper95 = sorted[static_cast<std::size_t>(u - 1)];
  return q;
}

}  // namespace

bool IsCensored(const std::string& metric) {
  if (metric.rfind("time_to_formation_s[", 0) == 0) return true;
  return std::any_of(std::begin(kCensoredMetrics), std::end(kCensoredMetrics),
                     [&](const char* name) { return metric == name; });
}

EventSelector Effective(const EventClass& c, EventSelector s) {
  if (s.who.empty()) s.who = c.default_who;
  return s;
}

bool Matches(const EventClass& c, const EventSelector& s, const EventRow& e) {
  if (e.kind != c.kind) return false;
  if (!s.who.empty() && s.who != "any") {
    if (s.who == "leader") {
      if (e.a != 0) return false;
    } else if (s.who == "followers") {
      if (!c.pair && e.a == 0) return false;
    } else if (AircraftLabel(e.a) != s.who && (e.b < 0 || AircraftLabel(e.b) != s.who)) {
      return false;
    }
  }
  if (!s.pair.empty() && s.pair != "any") {
    if (e.b < 0) return false;
    if (s.pair == "leader-follower") {
      if (e.a != 0) return false;
    } else if (s.pair == "follower-follower") {
      if (e.a == 0) return false;
    } else if (WhoLabel(e.a, e.b) != s.pair && WhoLabel(e.b, e.a) != s.pair) {
      return false;
    }
  }
  if (!s.phase.empty()) {
    const auto colon = s.phase.find(':');
    if (colon == std::string::npos) {
      if (e.phase != s.phase) return false;
    } else if (e.phase != s.phase.substr(0, colon) || e.phase_object != s.phase.substr(colon + 1)) {
      return false;
    }
  }
  if (!s.object.empty() && e.object != s.object) return false;
  for (const std::string& w : s.while_) {
    bool negated = false;
    const Circumstance* circ = FindCircumstance(w, &negated);
    if (!circ || e.*circ->flag == negated) return false;
  }
  return true;
}

namespace {

/// The statistics of one metric over the runs: `v` its finite values, `never` the runs whose
/// value is "never" (beyond every bound).
MetricStat Describe(const std::string& name, std::vector<double> v, long never) {
  MetricStat m;
  m.name = name;
  m.never = never;
  const long finite = static_cast<long>(v.size());
  m.n = finite + m.never;
  if (finite > 0) {
    double sum = 0;
    for (double x : v) sum += x;
    m.mean = sum / finite;
    double ss = 0;
    for (double x : v) ss += (x - m.mean) * (x - m.mean);
    m.sd = finite > 1 ? std::sqrt(ss / (finite - 1)) : 0.0;
    const double t =
        finite > 1 ? boost::math::quantile(boost::math::students_t(finite - 1.0), 0.975) : 0.0;
    m.mean_lower95 = m.mean - t * m.sd / std::sqrt(static_cast<double>(finite));
    m.mean_upper95 = m.mean + t * m.sd / std::sqrt(static_cast<double>(finite));
  }
  if (m.n > 0) {
    v.insert(v.end(), static_cast<std::size_t>(m.never), kNever);
    std::sort(v.begin(), v.end());
    m.min = v.front();
    m.max = v.back();
    for (double p : {0.01, 0.05, 0.50, 0.90, 0.95, 0.99})
      m.quantiles.push_back(QuantileWithInterval(v, p));
  }
  return m;
}

/// A run that flew to its end with a shape ordered after the start: it could miss one.
bool OrderedAShape(const RunRecord& r) {
  static const std::size_t commanded = MetricIndex("formations_commanded");
  return r.status == "ok" && r.metrics[commanded] > 0;
}

/// A run that ordered a shape after the start and did not reach every one: its time to
/// formation is "never" (the mean of the shapes it reached says nothing of the one it did not).
bool Unreached(const RunRecord& r) {
  static const std::size_t commanded = MetricIndex("formations_commanded"),
                           reached = MetricIndex("formations_reached");
  return OrderedAShape(r) && r.metrics[reached] < r.metrics[commanded];
}

/// Each metric column over the ok runs; a censored one with the unreached runs as never.
void MetricColumns(const std::vector<RunRecord>& rows, CampaignStats* s) {
  for (std::size_t c = 0; c < kMetricColumns.size(); ++c) {
    const bool censored = IsCensored(kMetricColumns[c]);
    std::vector<double> v;
    long never = 0;
    for (const RunRecord& r : rows) {  // run-id order
      if (censored && Unreached(r)) {
        ++never;
      } else if (r.status == "ok" && std::isfinite(r.metrics[c])) {
        v.push_back(r.metrics[c]);
      }
    }
    s->metrics.push_back(Describe(kMetricColumns[c], std::move(v), never));
  }
}

/// The time to each shape ordered after the start, by the shape's name (ShapeTimeMetric), over
/// the ok runs that ordered it: a run that did not reach it is never. A run that ordered a
/// shape twice counts the slower.
void ShapeTimes(const std::vector<RunRecord>& rows, CampaignStats* s) {
  std::vector<std::string> names;  // in the order first seen
  std::map<std::string, std::pair<std::vector<double>, long>> by;
  for (const RunRecord& r : rows) {
    if (r.status != "ok") continue;
    std::map<std::string, double> slowest;
    for (std::size_t i = 1; i < r.formations.size(); ++i) {
      const FormationRow& f = r.formations[i];
      const double t = std::isnan(f.reached_after_s) ? kNever : f.reached_after_s;
      auto [it, fresh] = slowest.emplace(f.shape, t);
      if (!fresh) it->second = std::max(it->second, t);
    }
    for (const auto& [shape, t] : slowest) {
      if (!by.count(shape)) names.push_back(shape);
      auto& [v, never] = by[shape];
      if (std::isinf(t)) {
        ++never;
      } else {
        v.push_back(t);
      }
    }
  }
  for (const std::string& shape : names) {
    auto& [v, never] = by[shape];
    s->metrics.push_back(Describe(ShapeTimeMetric(shape), std::move(v), never));
  }
}

}  // namespace

std::string ShapeTimeMetric(const std::string& shape) {
  return "time_to_formation_s[" + shape + "]";
}

namespace {

/// Whether run `r` is among those event class `ec` counts: the runs that ordered a shape, or
/// every run simulated.
bool CountsFor(const EventClass& ec, const RunRecord& r) {
  return ec.of_ordering_runs ? OrderedAShape(r) : std::isfinite(r.metrics[MetricIndex("steps")]);
}

/// The runs with an event of `ec` that `sel` selects, among the runs the class counts.
EventStat SelectEvents(const std::vector<RunRecord>& rows, const EventClass& ec,
                       const EventSelector& sel) {
  EventStat e;
  e.name = ec.metric;
  e.selector = sel.Text();
  for (const RunRecord& r : rows) {
    if (!CountsFor(ec, r)) continue;
    ++e.n;
    long here = 0;
    for (const EventRow& ev : r.events) here += Matches(ec, sel, ev);
    e.count += here;
    e.events += here > 0;
  }
  e.probability = e.n ? static_cast<double>(e.events) / e.n : 0.0;
  ClopperPearson(e.events, e.n, &e.lower95, &e.upper95);
  return e;
}

/// The share of runs (kRunShares) whose status is not ok.
EventStat FailedShare(const std::vector<RunRecord>& rows) {
  EventStat e;
  e.name = kRunShares[0];
  for (const RunRecord& r : rows) {
    ++e.n;
    if (r.status != "ok") ++e.events, ++e.count;
  }
  e.probability = e.n ? static_cast<double>(e.events) / e.n : 0.0;
  ClopperPearson(e.events, e.n, &e.lower95, &e.upper95);
  return e;
}

/// `ec` against exposure: the class's own events (the followers' for theirs) over the runs it
/// counts, and the exposure of what has them.
ClassExposure ExposureOf(const std::vector<RunRecord>& rows, const EventClass& ec) {
  const EventSelector own = Effective(ec, {});
  ClassExposure x;
  x.name = ec.metric;
  const bool followers = !ec.pair && own.who == "followers";
  x.unit = ec.pair ? "pair_s" : followers ? "follower_s" : "aircraft_s";
  std::array<long, kExposedCount> with{};
  std::array<double, kExposedCount> held{};
  for (const RunRecord& r : rows) {  // run-id order
    if (!CountsFor(ec, r)) continue;
    for (const EventRow& ev : r.events) {
      if (!Matches(ec, own, ev)) continue;
      ++x.events;
      for (int k = 0; k < kExposedCount; ++k) with[k] += Had(ev, static_cast<Exposed>(k));
    }
    for (const ExposureRow& u : r.exposure) {
      if (ec.pair ? u.b < 0 : (u.b >= 0 || (followers && u.a == 0))) continue;
      x.exposure_s += u.flown_s;
      for (int k = 0; k < kExposedCount; ++k) held[k] += u.*kExposedSeconds[k];
    }
  }
  for (int k = 0; k < kExposedCount; ++k) {
    ExposureStat e;
    e.circumstance = ExposedName(static_cast<Exposed>(k));
    e.events = with[k];
    e.exposure_s = held[k];
    e.event_share = x.events ? static_cast<double>(with[k]) / x.events : 0.0;
    e.exposure_share = x.exposure_s > 0 ? held[k] / x.exposure_s : 0.0;
    e.ratio = ExposureRateRatio(with[k], x.events, held[k], x.exposure_s);
    x.rows.push_back(e);
  }
  return x;
}

/// Breakdowns of `ec`: every value seen of every dimension (who or pair, phase, while), each
/// a selection of its own; then its exposure. None when the class has no event.
void AddBreakdownsAndExposure(const std::vector<RunRecord>& rows, const EventClass& ec,
                              CampaignStats* s) {
  std::set<std::string> who, pair_names, phases;
  bool any = false;
  for (const RunRecord& r : rows) {
    for (const EventRow& ev : r.events) {
      if (ev.kind != ec.kind) continue;
      any = true;
      if (ec.pair) {
        pair_names.insert(WhoLabel(ev.a, ev.b));
      } else {
        who.insert(AircraftLabel(ev.a));
      }
      phases.insert(ev.phase_object.empty() ? ev.phase : ev.phase + ":" + ev.phase_object);
    }
  }
  if (!any) return;
  std::vector<EventSelector> sels;
  auto dimension = [&](const std::string& by) {
    EventBreakdown b;
    b.name = ec.metric;
    b.by = by;
    // Along phase and circumstance, the class's own (followers') events: the leader's are
    // in its own row of the `who` dimension and its own headline figure.
    for (const EventSelector& sel : sels) {
      b.rows.push_back(SelectEvents(rows, ec, by == "who" ? sel : Effective(ec, sel)));
    }
    s->breakdown.push_back(b);
    sels.clear();
  };
  auto add = [&](std::string EventSelector::*field, const std::string& value) {
    EventSelector sel;
    sel.*field = value;
    sels.push_back(sel);
  };
  if (ec.pair) {
    for (const char* pc : {"leader-follower", "follower-follower"}) add(&EventSelector::pair, pc);
    for (const std::string& p : pair_names) add(&EventSelector::pair, p);
    dimension("pair");
  } else {
    for (const std::string& w : who) add(&EventSelector::who, w);
    dimension("who");
  }
  for (const std::string& p : phases) add(&EventSelector::phase, p);
  dimension("phase");
  for (const Circumstance& c : kCircumstances) {
    // The contact split is the obstacle contacts', the time avoiding the missed shapes'.
    const std::string about = c.about;
    if (about == "obstacle" && std::string(ec.kind) != "obstacle_contact") continue;
    if (about == "formation" && std::string(ec.kind) != "formation_unreached") continue;
    for (const char* w : {c.name, c.negation}) {
      if (!w) continue;
      EventSelector sel;
      sel.while_ = {w};
      sels.push_back(sel);
    }
  }
  dimension("while");
  s->exposure.push_back(ExposureOf(rows, ec));
}

}  // namespace

CampaignStats ComputeStats(const std::vector<RunRecord>& rows,
                           const std::vector<Requirement>& requirements) {
  CampaignStats s;
  s.runs = static_cast<long>(rows.size());
  for (const RunRecord& r : rows) ++s.statuses[r.status];
  MetricColumns(rows, &s);
  ShapeTimes(rows, &s);
  for (const EventClass& ec : kEventClasses) {
    s.events.push_back(SelectEvents(rows, ec, Effective(ec, {})));
    if (!ec.pair && std::string(ec.default_who) == "followers" &&
        ec.metric != std::string("stalled") && !ec.of_ordering_runs) {
      EventSelector leader;
      leader.who = "leader";
      s.events.push_back(SelectEvents(rows, ec, leader));  // the leader's own, apart
    }
  }
  s.events.push_back(FailedShare(rows));
  for (const EventClass& ec : kEventClasses) AddBreakdownsAndExposure(rows, ec, &s);
  for (const Requirement& q : requirements) {
    if (const EventClass* ec = FindEventClass(q.metric)) {
      s.selected.push_back(SelectEvents(rows, *ec, Effective(*ec, q.select)));
    }
  }
  return s;
}

std::vector<GateResult> EvaluateRequirements(const CampaignStats& s,
                                             const std::vector<Requirement>& reqs) {
  std::vector<GateResult> out;
  for (const Requirement& q : reqs) {
    GateResult g;
    g.requirement = q;
    std::ostringstream label;
    const EventClass* ec = FindEventClass(q.metric);
    const std::string want = ec ? Effective(*ec, q.select).Text() : "";
    const EventStat* e = nullptr;  // the requirements' own selections, then the standard ones
    for (const std::vector<EventStat>* pool : {&s.selected, &s.events}) {
      for (const EventStat& x : *pool) {
        if (!e && x.name == q.metric && x.selector == want) e = &x;
      }
    }
    if (e) {
      if (q.stat == "probability") g.value = e->probability, g.known = true;
      if (q.stat == "probability_lower95") g.value = e->lower95, g.known = true;
      if (q.stat == "probability_upper95") g.value = e->upper95, g.known = true;
      label << "P(" << e->Label() << ") " << q.stat << " (" << e->events << " of " << e->n << ")";
    }
    for (const MetricStat& m : s.metrics) {
      if (m.name != q.metric || m.n == 0) continue;
      label << m.name << " " << q.stat << " (n = " << m.n;
      if (m.never > 0) {
        label << ", " << m.never << " never = " << std::setprecision(3)
              << 100.0 * static_cast<double>(m.never) / static_cast<double>(m.n) << " %"
              << std::setprecision(6);
      }
      label << ")";
      // With "never" among the runs, a mean or a spread of the times is never (beyond every
      // bound), not the finite values' own.
      const bool unbounded = m.never > 0;
      if (q.stat == "mean") g.value = unbounded ? kNever : m.mean, g.known = true;
      if (q.stat == "mean_lower95") g.value = unbounded ? kNever : m.mean_lower95, g.known = true;
      if (q.stat == "mean_upper95") g.value = unbounded ? kNever : m.mean_upper95, g.known = true;
      if (q.stat == "sd") g.value = unbounded ? kNever : m.sd, g.known = true;
      if (q.stat == "min") g.value = m.min, g.known = true;
      if (q.stat == "max") g.value = m.max, g.known = true;
      for (const QuantileStat& qs : m.quantiles) {
        const std::string p = "p" + std::to_string(static_cast<int>(std::lround(qs.p * 100)));
        if (q.stat == p) g.value = qs.value, g.known = true;
        if (q.stat == p + "_lower95") g.value = qs.lower95, g.known = true;
        if (q.stat == p + "_upper95") g.value = qs.upper95, g.known = true;
      }
    }
    std::ostringstream t;
    t.precision(6);
    if (!g.known) {
      t << q.metric << " " << q.stat << ": no such metric or statistic, or no run has a value";
      g.pass = false;
    } else {
      g.pass = (!q.min || g.value >= *q.min) && (!q.max || g.value <= *q.max);
      // A mean or a spread with "never" among the runs is no figure: no bound holds it.
      if (std::isinf(g.value) && !ec && !IsProbability(q.metric) &&
          (q.stat.rfind("mean", 0) == 0 || q.stat == "sd")) {
        g.pass = false;
      }
      t << label.str() << " = ";
      if (std::isinf(g.value) && g.value > 0) {
        t << "never";
      } else {
        t << g.value;
      }
      if (q.min) t << (g.value >= *q.min ? " >= " : " < ") << *q.min;
      if (q.max) t << (g.value <= *q.max ? " <= " : " > ") << *q.max;
    }
    t << ": " << (g.pass ? "pass" : "FAIL");
    // An upper bound on a probability that these runs could not show even with no event at all
    // (0 events in n give an upper 95 % limit of about 3.7 / n): the FAIL says so and how many
    // runs would.
    if (e && !g.pass && q.stat == "probability_upper95" && q.max && e->n > 0) {
      double lo = 0, least = 1;
      ClopperPearson(0, e->n, &lo, &least);
      if (least > *q.max) {
        long need = e->n;
        for (double up = least; up > *q.max; ClopperPearson(0, need, &lo, &up)) {
          need = std::max(need + 1, static_cast<long>(std::ceil(need * up / *q.max)));
        }
        while (need > 1) {  // the least n that shows it (the bound falls with n)
          double up = 1;
          ClopperPearson(0, need - 1, &lo, &up);
          if (up > *q.max) break;
          --need;
        }
        t << " (cannot pass on " << e->n << " runs: 0 events give " << least << "; it needs "
          << need << ")";
      }
    }
    g.text = t.str();
    out.push_back(g);
  }
  return out;
}

namespace {
std::string Xml(const std::string& s) {
  std::string o;
  for (char c : s) {
    switch (c) {
      case '&':
        o += "&amp;";
        break;
      case '<':
        o += "&lt;";
        break;
      case '>':
        o += "&gt;";
        break;
      case '"':
        o += "&quot;";
        break;
      default:
        o += c;
    }
  }
  return o;
}
}  // namespace

std::string JUnitXml(const std::string& campaign, const std::vector<GateResult>& g) {
  long failures = 0;
  for (const GateResult& r : g) failures += !r.pass;
  std::ostringstream x;
  x << "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n"
    << "<testsuites tests=\"" << g.size() << "\" failures=\"" << failures << "\">\n"
    << "  <testsuite name=\"" << Xml(campaign) << "\" tests=\"" << g.size() << "\" failures=\""
    << failures << "\">\n";
  for (const GateResult& r : g) {
    const Requirement& q = r.requirement;
    x << "    <testcase classname=\"" << Xml(campaign) << "\" name=\""
      << Xml(q.metric + " " + q.stat) << "\">";
    if (!r.pass)
      x << "<failure message=\"" << Xml(r.text) << "\">" << Xml(q.origin) << "</failure>";
    x << "</testcase>\n";
  }
  x << "  </testsuite>\n</testsuites>\n";
  return x.str();
}

}  // namespace wingman::mc
