#include "wingman/mc/design.h"

#include <omp.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <limits>
#include <stdexcept>

#include "wingman/mc/stats.h"

namespace wingman::mc {

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

/// Whether the selector takes aircraft `i` (an aircraft's own classes).
bool TakesAircraft(const EventSelector& s, int i) {
  if (s.who.empty() || s.who == "any") return true;
  if (s.who == "leader") return i == 0;
  if (s.who == "followers") return i > 0;
  return AircraftLabel(i) == s.who;
}

/// Whether the selector takes the pair (a, b).
bool TakesPair(const EventSelector& s, int a, int b) {
  if (!s.who.empty() && s.who != "any" && s.who != "followers") {
    if (s.who == "leader" ? a != 0 : AircraftLabel(a) != s.who && AircraftLabel(b) != s.who) {
      return false;
    }
  }
  if (s.pair.empty() || s.pair == "any") return true;
  if (s.pair == "leader-follower") return a == 0;
  if (s.pair == "follower-follower") return a != 0;
  return WhoLabel(a, b) == s.pair || WhoLabel(b, a) == s.pair;
}

/// The continuous margin of an event class on the run's rows (before Violates' sign).
double ClassMargin(const EventClass& ec, const EventSelector& s, const ScenarioSpec& base,
                   const RunRecord& r) {
  const std::string kind = ec.kind;
  if (kind == "collision" || kind == "separation") {
    const double limit = kind == "collision" ? base.metrics.collision_distance_m
                                             : base.metrics.separation_distance_m;
    double least = kInf;
    for (const PairRow& p : r.pairs) {
      if (TakesPair(s, p.a, p.b)) least = std::min(least, p.min_m - limit);
    }
    return least;
  }
  if (kind == "nfz_entry" || kind == "obstacle_contact") {
    const std::string object_kind = kind == "nfz_entry" ? "zone" : "obstacle";
    double least = kInf;
    for (const ClearanceRow& c : r.clearances) {
      if (c.object_kind != object_kind || !TakesAircraft(s, c.aircraft)) continue;
      if (!s.object.empty() && c.object != s.object) continue;
      least = std::min(least, c.min_m);
    }
    return least;
  }
  if (kind == "formation_unreached") {
    double margin = kInf;
    const double end = r.metrics[MetricIndex("end_time_s")];
    for (std::size_t k = 1; k < r.formations.size(); ++k) {
      const FormationRow& f = r.formations[k];
      if (f.commanded_s <= 0.0 || (!s.object.empty() && f.shape != s.object)) continue;
      const double close = k + 1 < r.formations.size() ? r.formations[k + 1].commanded_s : end;
      if (!std::isnan(f.reached_after_s)) {
        margin = std::min(margin, close - (f.commanded_s + f.reached_after_s));
      }
    }
    for (const EventRow& e : r.events) {
      if (e.kind != kind || !TakesAircraft(s, e.a)) continue;
      if (!s.object.empty() && e.object != s.object) continue;
      margin = std::min(margin, -std::max(1e-3, e.final - base.metrics.formation_tolerance_m));
    }
    return margin;
  }
  for (const EventRow& e : r.events) {  // stalled, envelope_exit, non_finite: no distance
    if (Matches(ec, s, e)) return -1.0;
  }
  return 1.0;
}

}  // namespace

Requirement EventRequirement(const std::string& name) {
  Requirement q;
  q.metric = name;
  q.stat = "probability";
  q.origin = "--event " + name;
  if (!FindEventClass(name) && name != "failed") {
    throw std::invalid_argument("--event: '" + name +
                                "' is not an event class (collision, separation_below_threshold, "
                                "nfz_incursion, obstacle_contact, stalled, envelope_exit, "
                                "non_finite, formation_unreached) or failed");
  }
  return q;
}

bool Violates(const Requirement& q, const ScenarioSpec& base, const RunRecord& r) {
  if (q.metric == "failed") return r.status != "ok";
  if (const EventClass* ec = FindEventClass(q.metric)) {
    if (ec->of_ordering_runs && r.status != "ok") return false;  // not counted (ComputeStats)
    const EventSelector s = Effective(*ec, q.select);
    return std::any_of(r.events.begin(), r.events.end(),
                       [&](const EventRow& e) { return Matches(*ec, s, e); });
  }
  const std::size_t col = MetricIndex(q.metric);
  if (col == kMetricColumns.size()) {
    throw std::invalid_argument(q.origin + ": '" + q.metric +
                                "' has no value per run (a metric column, an event class or "
                                "failed is needed)");
  }
  (void)base;
  return !(Margin(q, base, r) > 0.0);
}

double Margin(const Requirement& q, const ScenarioSpec& base, const RunRecord& r) {
  if (q.metric == "failed") return r.status == "ok" ? 1.0 : -1.0;
  if (const EventClass* ec = FindEventClass(q.metric)) {
    const EventSelector s = Effective(*ec, q.select);
    const double m = ClassMargin(*ec, s, base, r);
    const bool violates = Violates(q, base, r);
    // The events decide: a selector the rows cannot resolve (phase, while) or an event at the
    // margin's edge.
    if (violates) return std::min(m, 0.0);
    return m > 0.0 ? m : std::numeric_limits<double>::min();
  }
  const std::size_t col = MetricIndex(q.metric);
  if (col == kMetricColumns.size()) {
    throw std::invalid_argument(q.origin + ": '" + q.metric +
                                "' has no value per run (a metric column, an event class or "
                                "failed is needed)");
  }
  if (r.status != "ok") return -kInf;
  double v = r.metrics[col];
  if (IsCensored(q.metric)) {
    const double commanded = r.metrics[MetricIndex("formations_commanded")];
    if (commanded > 0 && r.metrics[MetricIndex("formations_reached")] < commanded) v = kInf;
  }
  if (std::isnan(v)) return -kInf;
  double m = kInf;
  if (q.max) m = std::min(m, *q.max - v);
  if (q.min) m = std::min(m, v - *q.min);
  return std::isnan(m) ? -kInf : m;
}

PointFlyer::PointFlyer(const CampaignSpec& c, PointStoreOptions opt)
    : c_(c), opt_(std::move(opt)), ctx_(MakeRunContext(c_)), cube_(UnitCubeOf(c_)) {
  auto meta = CampaignMeta(c_, 1, 1);
  meta["design"] = opt_.kind;
  meta["design_options"] = opt_.options;
  WriterLock lock(opt_.path);
  if (std::filesystem::exists(opt_.path) && Store::HoldsNothing(opt_.path)) {
    for (const char* suffix : {"", "-wal", "-shm"}) std::remove((opt_.path + suffix).c_str());
  }
  if (!std::filesystem::exists(opt_.path)) {
    store_ = std::make_unique<Store>(Store::Create(opt_.path, meta, std::move(lock)));
    return;
  }
  store_ = std::make_unique<Store>(Store::Open(opt_.path, std::move(lock)));
  (void)store_->Verify();
  const auto have = store_->Meta();
  auto get = [&](const char* k) {
    const auto it = have.find(k);
    return it == have.end() ? std::string() : it->second;
  };
  if (get("config_hash") != c_.hash || get("design") != opt_.kind ||
      get("design_options") != opt_.options) {
    throw StoreError(opt_.path + " holds other runs (" +
                     (get("design").empty() ? "a campaign" : get("design")) + " of '" +
                     get("campaign_name") + "', " + get("design_options") +
                     "); this command flies " + opt_.kind + " " + opt_.options +
                     ". Use a new --out directory; wingman never overwrites a store.");
  }
}

PointFlyer::~PointFlyer() = default;

std::vector<RunRecord> PointFlyer::Fly(long first, const std::vector<std::vector<double>>& points,
                                       const std::string& what) {
  const long n = static_cast<long>(points.size());
  std::vector<RunRecord> out(points.size());
  std::vector<long> todo;
  for (long i = 0; i < n; ++i) {
    RunRecord& r = out[static_cast<std::size_t>(i)];
    if (!store_->Read(first + i, &r)) {
      todo.push_back(i);
      continue;
    }
    if (UnitOf(r.dispersed_json) != points[static_cast<std::size_t>(i)]) {
      throw StoreError(opt_.path + ": run " + std::to_string(first + i) +
                       " is stored at another point than this command flies there; the store "
                       "was written by another version. Use a new --out directory.");
    }
    ++reused_;
  }
  const auto t0 = std::chrono::steady_clock::now();
  auto last = t0;
  const int threads = opt_.threads > 0 ? opt_.threads : omp_get_max_threads();
  constexpr long kChunk = 256;  // stored together: a kill loses at most one chunk
  for (std::size_t begin = 0; begin < todo.size(); begin += kChunk) {
    const std::size_t end = std::min(todo.size(), begin + static_cast<std::size_t>(kChunk));
    const long batches = static_cast<long>((end - begin + kRunsPerBatch - 1) / kRunsPerBatch);
#pragma omp parallel for schedule(dynamic) num_threads(threads)
    for (long b = 0; b < batches; ++b) {
      const std::size_t lo = begin + static_cast<std::size_t>(b) * kRunsPerBatch;
      const std::size_t hi = std::min(end, lo + kRunsPerBatch);
      std::vector<long> ids;
      std::vector<std::vector<double>> units;
      for (std::size_t k = lo; k < hi; ++k) {
        ids.push_back(first + todo[k]);
        units.push_back(points[static_cast<std::size_t>(todo[k])]);
      }
      std::vector<RunRecord> recs = ExecuteRuns(c_, ctx_, ids, {}, units);
      for (std::size_t k = lo; k < hi; ++k) {
        out[static_cast<std::size_t>(todo[k])] = std::move(recs[k - lo]);
      }
    }
    std::vector<RunRecord> rows;
    for (std::size_t k = begin; k < end; ++k)
      rows.push_back(out[static_cast<std::size_t>(todo[k])]);
    store_->Write(rows);
    flown_ += static_cast<long>(rows.size());
    const auto now = std::chrono::steady_clock::now();
    if (opt_.progress &&
        (std::chrono::duration<double>(now - last).count() >= 2.0 || end == todo.size())) {
      last = now;
      const double s = std::chrono::duration<double>(now - t0).count();
      std::fprintf(stderr, "%s: %zu/%zu runs flown (%ld stored before), %.0f s\n", what.c_str(),
                   end, todo.size(), n - static_cast<long>(todo.size()), s);
    }
  }
  return out;
}

}  // namespace wingman::mc
