#include "wingman/analysis/falsify.h"

#include <omp.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>
#include <memory>
#include <nlohmann/json.hpp>
#include <pagmo/algorithms/cmaes.hpp>
#include <pagmo/population.hpp>
#include <pagmo/problem.hpp>
#include <set>
#include <sstream>

#include "wingman/mc/design.h"
#include "wingman/mc/runner.h"
#include "wingman/mc/stats.h"
#include "wingman/mc/store.h"
#include "wingman/random.h"

namespace wingman::analysis {

namespace {

namespace fs = std::filesystem;

/// The search's box: (0, 1) with room for SampleRun's open interval (a normal's 4.75 sd).
constexpr double kLo = 1e-6, kHi = 1.0 - 1e-6;
/// CMA-ES's initial step, in units of the box (Hansen's tutorial: a quarter to a third of it).
constexpr double kSigma0 = 0.3;
/// A restart that found a failure goes on this many generations (its neighbourhood), then the
/// search starts again elsewhere: the top failures should be distinct.
constexpr int kGenerationsAfterFailure = 5;
/// The stopping rule both methods share, kept per restart: `kGenerationsAfterFailure`
/// generations after its first failure, or `stagnation` generations without a better margin.
struct RestartClock {
  long before_failures;  ///< failures stored when the restart began
  int stagnation;
  int since_best{0}, since_failure{-1};
  /// After a generation: "failure", "stagnation", or nullptr to go on.
  const char* Tick(bool better, long failures) {
    since_best = better ? 0 : since_best + 1;
    if (since_failure >= 0) {
      ++since_failure;
    } else if (failures > before_failures) {
      since_failure = 0;
    }
    if (since_failure >= kGenerationsAfterFailure) return "failure";
    if (since_best >= stagnation) return "stagnation";
    return nullptr;
  }
};
/// Converged: every coordinate of a generation within this of the others.
constexpr double kConvergedSpread = 1e-3;
/// The optimiser's value of a margin: finite (a failed run's -inf, a pair-less run's +inf).
constexpr double kMarginCap = 1e9;
/// The initial population's stream: (search seed, restart, this).
constexpr std::uint64_t kStreamFalsify = 0xFA151F00ULL;
/// The baseline's chunk: flown, then stored (a kill loses at most one).
constexpr long kBaselineChunk = 256;
/// What fixes the points (the store's `design_options`): the budget is not in it, since the
/// points of a smaller budget are the first ones of a larger.
constexpr const char* kCmaes = "cmaes-ipop/1";
constexpr const char* kCem = "cem/1";

double Fitness(double margin) {
  if (std::isnan(margin)) return kMarginCap;
  return std::clamp(margin, -kMarginCap, kMarginCap);
}

std::string Num(double v) {
  std::ostringstream s;
  s.precision(4);
  s << v;
  return s.str();
}

std::string RequirementText(const mc::Requirement& q) {
  std::string t = q.metric;
  const std::string sel = q.select.Text();
  if (!sel.empty()) t += " (" + sel + ")";
  t += " " + q.stat;
  if (q.min) t += " >= " + Num(*q.min);
  if (q.max) t += (q.min ? ", <= " : " <= ") + Num(*q.max);
  return t;
}

/// The evaluations the optimiser asks for and the values it is told (ask and tell around
/// pagmo's evolve, which evaluates one point after the other): while `recording`, fitness()
/// notes the point; then it returns the flown margins in the same order.
struct AskTell {
  bool recording{true};
  std::vector<std::vector<double>> asked;
  std::vector<double> told;
  std::size_t next{0};
};

/// The pagmo problem: minimise the requirement's margin over the box.
struct MarginProblem {
  std::shared_ptr<AskTell> at;
  int dims{1};
  [[nodiscard]] pagmo::vector_double fitness(const pagmo::vector_double& x) const {
    if (at->recording) {
      at->asked.push_back(x);
      return {0.0};
    }
    if (at->next >= at->told.size() || at->asked[at->next] != x) {
      throw std::logic_error("falsify: CMA-ES asked for another point than it proposed");
    }
    return {at->told[at->next++]};
  }
  [[nodiscard]] std::pair<pagmo::vector_double, pagmo::vector_double> get_bounds() const {
    return {pagmo::vector_double(static_cast<std::size_t>(dims), kLo),
            pagmo::vector_double(static_cast<std::size_t>(dims), kHi)};
  }
};

/// The search's state over its evaluations (run ids 0, 1, ...).
class Search {
 public:
  Search(const mc::CampaignSpec& c, const mc::Requirement& q, const FalsifyOptions& opt,
         mc::PointFlyer* flyer)
      : c_(c), q_(q), opt_(opt), flyer_(flyer), t0_(std::chrono::steady_clock::now()) {}

  /// Flies the points as the next run ids; returns their optimiser values.
  std::vector<double> Evaluate(const std::vector<std::vector<double>>& points) {
    const std::vector<mc::RunRecord> recs = flyer_->Fly(used_, points, "falsify");
    std::vector<double> out;
    const ScenarioSpec& base = flyer_->context().base;
    for (std::size_t i = 0; i < recs.size(); ++i) {
      const mc::RunRecord& r = recs[i];
      const double m = mc::Margin(q_, base, r);
      out.push_back(Fitness(m));
      margins_.push_back(m);
      if (m < best_margin_ || best_run_ < 0) {
        best_margin_ = m;
        best_run_ = r.run_id;
      }
      if (mc::Violates(q_, base, r)) {
        if (failures_.empty()) first_failure_ = r.run_id + 1;
        Failure f;
        f.run = r.run_id;
        f.point = points[i];
        f.margin = m;
        f.log_density = mc::DrawLogDensity(c_, f.point);
        f.signature = FailureSignature(q_, base, r);
        f.dispersed_json = r.dispersed_json;
        failures_.push_back(std::move(f));
      }
    }
    used_ += static_cast<long>(points.size());
    Progress(false);
    return out;
  }

  void Progress(bool last) {
    if (!opt_.progress) return;
    const auto now = std::chrono::steady_clock::now();
    if (!last && std::chrono::duration<double>(now - last_line_).count() < 2.0) return;
    last_line_ = now;
    std::fprintf(stderr,
                 "falsify: %ld/%ld runs (%ld flown, %ld stored before), restart %d, least margin "
                 "%.4g (run %ld), %zu failures, %.0f s\n",
                 used_, opt_.budget, flyer_->flown(), flyer_->reused(), restart_, best_margin_,
                 best_run_, failures_.size(), std::chrono::duration<double>(now - t0_).count());
  }

  long used_{0};
  int restart_{0};
  long first_failure_{0};
  double best_margin_{std::numeric_limits<double>::infinity()};
  long best_run_{-1};
  std::vector<Failure> failures_;
  std::vector<double> margins_;  ///< of every evaluation, in run-id order
  /// Of the restarts' initial points (uniform: the campaign's distribution): a typical run's.
  std::vector<double> random_log_density_;
  const mc::CampaignSpec& c_;

 private:
  const mc::Requirement& q_;
  const FalsifyOptions& opt_;
  mc::PointFlyer* flyer_;
  std::chrono::steady_clock::time_point t0_, last_line_{};
};

/// A restart of `lambda` points a generation, from the next run id.
Restart BeginRestart(int lambda, const Search& s) {
  Restart R;
  R.lambda = lambda;
  R.first_run = s.used_;
  R.best_margin = std::numeric_limits<double>::infinity();
  return R;
}

/// Notes a batch's values `f` (run ids first, first + 1, ...) in the restart's best; whether
/// one was better.
bool NoteBest(const std::vector<double>& f, long first, Restart& R) {
  bool better = false;
  for (std::size_t i = 0; i < f.size(); ++i) {
    if (f[i] < R.best_margin) {
      R.best_margin = f[i];
      R.best_run = first + static_cast<long>(i);
      better = true;
    }
  }
  return better;
}

/// The widest spread of a coordinate over the points.
double Spread(const std::vector<std::vector<double>>& points, int dims) {
  double spread = 0;
  for (int j = 0; j < dims; ++j) {
    double lo = kHi, hi = kLo;
    for (const auto& x : points) {
      lo = std::min(lo, x[static_cast<std::size_t>(j)]);
      hi = std::max(hi, x[static_cast<std::size_t>(j)]);
    }
    spread = std::max(spread, hi - lo);
  }
  return spread;
}

/// One CMA-ES restart's generations after its initial population `init` (values `f0`):
/// each is asked of a copy of the optimiser, flown as one batch, then told to the optimiser.
/// Returns why the restart stopped.
const char* EvolveCmaes(const FalsifyOptions& opt, int dims, Search* s,
                        const std::vector<std::vector<double>>& init, const std::vector<double>& f0,
                        long before_failures, int stagnation, Restart& R) {
  auto at = std::make_shared<AskTell>();
  pagmo::problem prob{MarginProblem{at, dims}};
  pagmo::population pop(prob, 0u, static_cast<unsigned>(opt.seed));
  for (std::size_t i = 0; i < init.size(); ++i) pop.push_back(init[i], {f0[i]});
  const auto algo_seed = static_cast<unsigned>(
      (opt.seed * 0x9E3779B97F4A7C15ULL + static_cast<std::uint64_t>(s->restart_)) >> 32);
  pagmo::cmaes algo(1u, -1, -1, -1, -1, kSigma0, 1e-6, 1e-6, true, true, algo_seed);
  RestartClock clock{before_failures, stagnation};
  if (static_cast<long>(s->failures_.size()) > before_failures) clock.since_failure = 0;
  for (;;) {
    at->recording = true;
    at->asked.clear();
    {
      pagmo::cmaes ask = algo;
      (void)ask.evolve(pop);  // pop by value: the copy evolves, not ours
    }
    if (at->asked.empty()) return "converged";
    const double spread = Spread(at->asked, dims);
    const long left = opt.budget - s->used_;
    std::vector<std::vector<double>> batch = at->asked;
    if (static_cast<long>(batch.size()) > left) batch.resize(static_cast<std::size_t>(left));
    const long first = s->used_;
    const std::vector<double> f = s->Evaluate(batch);
    const bool better = NoteBest(f, first, R);
    if (batch.size() < at->asked.size()) return "budget";
    at->recording = false;
    at->told = f;
    at->next = 0;
    pop = algo.evolve(pop);
    ++R.generations;
    if (const char* stop = clock.Tick(better, static_cast<long>(s->failures_.size()))) return stop;
    if (spread < kConvergedSpread) return "converged";
    if (s->used_ >= opt.budget) return "budget";
  }
}

/// CMA-ES (Hansen & Ostermeier 2001; pagmo2's `cmaes`, Hansen's tutorial "The CMA Evolution
/// Strategy", 2016) with IPOP restarts (Auger & Hansen, "A restart CMA evolution strategy with
/// increasing population size", CEC 2005): a restart doubles the population unless the one
/// before found a failure. Each restart begins with uniform points (EvolveCmaes goes on).
void RunCmaes(const FalsifyOptions& opt, int dims, Search* s, std::vector<Restart>* restarts) {
  const int lambda0 = std::max(5, 4 + static_cast<int>(std::floor(3.0 * std::log(dims))));
  int lambda = lambda0;
  while (s->used_ < opt.budget) {
    Restart R = BeginRestart(lambda, *s);
    // Stagnation: no better margin in this restart for this many generations (Hansen's
    // "TolStagnation" spirit, shortened: the budget is a few thousand runs).
    const int stagnation = 10 + static_cast<int>(std::ceil(10.0 * dims / lambda));
    // The initial population: uniform points, the campaign's own distribution.
    RandomStream rs(opt.seed, static_cast<std::uint64_t>(s->restart_), kStreamFalsify);
    std::vector<std::vector<double>> init(static_cast<std::size_t>(lambda));
    for (auto& x : init) {
      for (int j = 0; j < dims; ++j) x.push_back(std::clamp(rs.UniformOpen(), kLo, kHi));
    }
    const long room = opt.budget - s->used_;
    if (room < lambda) init.resize(static_cast<std::size_t>(room));
    const long before_failures = static_cast<long>(s->failures_.size());
    const long first = s->used_;
    for (const auto& x : init) s->random_log_density_.push_back(mc::DrawLogDensity(s->c_, x));
    const std::vector<double> f0 = s->Evaluate(init);
    NoteBest(f0, first, R);
    R.stop = static_cast<int>(init.size()) < lambda
                 ? "budget"
                 : EvolveCmaes(opt, dims, s, init, f0, before_failures, stagnation, R);
    R.runs = s->used_ - R.first_run;
    const bool found = static_cast<long>(s->failures_.size()) > before_failures;
    restarts->push_back(R);
    ++s->restart_;
    if (!found) lambda *= 2;
  }
}

/// The cross-entropy method for optimisation (Rubinstein & Kroese, "The Cross-Entropy
/// Method", 2004, ch. 4; de Boer et al., "A tutorial on the cross-entropy method", 2005): an
/// independent normal per coordinate (clipped to the box), refitted to the best kCemElite of
/// each batch of kCemBatch with smoothing kCemSmooth. The first batch of a restart is uniform.
/// Restarts as RunCmaes's: 5 batches after a failure, stagnation, or every sd below 1e-3.
constexpr int kCemBatch = 50, kCemElite = 10;
constexpr double kCemSmooth = 0.7;
void RunCem(const FalsifyOptions& opt, int dims, Search* s, std::vector<Restart>* restarts) {
  const auto d = static_cast<std::size_t>(dims);
  while (s->used_ < opt.budget) {
    Restart R = BeginRestart(kCemBatch, *s);
    RandomStream rs(opt.seed, static_cast<std::uint64_t>(s->restart_), kStreamFalsify);
    std::vector<double> mean(d, 0.5), sd(d, 0.0);
    const long before_failures = static_cast<long>(s->failures_.size());
    RestartClock clock{before_failures, 10 + static_cast<int>(std::ceil(10.0 * dims / kCemBatch))};
    for (int batch = 0;; ++batch) {
      std::vector<std::vector<double>> pts(static_cast<std::size_t>(kCemBatch));
      for (auto& x : pts) {
        for (std::size_t j = 0; j < d; ++j) {
          const double v = batch == 0 ? rs.UniformOpen() : mean[j] + sd[j] * rs.Normal();
          x.push_back(std::clamp(v, kLo, kHi));
        }
      }
      if (batch == 0) {
        for (const auto& x : pts) s->random_log_density_.push_back(mc::DrawLogDensity(s->c_, x));
      }
      const long left = opt.budget - s->used_;
      if (static_cast<long>(pts.size()) > left) pts.resize(static_cast<std::size_t>(left));
      const long first = s->used_;
      const std::vector<double> f = s->Evaluate(pts);
      const bool better = NoteBest(f, first, R);
      if (static_cast<int>(pts.size()) < kCemBatch || s->used_ >= opt.budget) {
        R.stop = "budget";
        break;
      }
      ++R.generations;
      std::vector<std::size_t> order(pts.size());
      for (std::size_t i = 0; i < order.size(); ++i) order[i] = i;
      std::stable_sort(order.begin(), order.end(),
                       [&](std::size_t a, std::size_t b) { return f[a] < f[b]; });
      double widest = 0;
      for (std::size_t j = 0; j < d; ++j) {
        double m = 0, v = 0;
        for (int e = 0; e < kCemElite; ++e) m += pts[order[static_cast<std::size_t>(e)]][j];
        m /= kCemElite;
        for (int e = 0; e < kCemElite; ++e) {
          const double dx = pts[order[static_cast<std::size_t>(e)]][j] - m;
          v += dx * dx;
        }
        const double sdj = std::sqrt(v / kCemElite);
        mean[j] = batch == 0 ? m : kCemSmooth * m + (1 - kCemSmooth) * mean[j];
        sd[j] = batch == 0 ? sdj : kCemSmooth * sdj + (1 - kCemSmooth) * sd[j];
        widest = std::max(widest, sd[j]);
      }
      if (const char* stop = clock.Tick(better, static_cast<long>(s->failures_.size()))) {
        R.stop = stop;
        break;
      }
      if (widest < kConvergedSpread) {
        R.stop = "converged";
        break;
      }
    }
    R.runs = s->used_ - R.first_run;
    restarts->push_back(R);
    ++s->restart_;
  }
}

std::vector<Failure> TopDistinct(std::vector<Failure> all, int k) {
  std::stable_sort(all.begin(), all.end(), [](const Failure& a, const Failure& b) {
    if (a.log_density != b.log_density) return a.log_density > b.log_density;
    return a.run < b.run;
  });
  std::vector<Failure> top;
  for (Failure& f : all) {
    if (static_cast<int>(top.size()) >= k) break;
    if (std::all_of(top.begin(), top.end(), [&](const Failure& t) { return Distinct(f, t); })) {
      top.push_back(std::move(f));
    }
  }
  return top;
}

void WriteText(const fs::path& p, const std::string& text) {
  std::ofstream out(p, std::ios::trunc);
  out << text;
  out.close();
  if (!out) throw mc::OutputFault(p.string(), errno);
}

/// The baseline's failure probability and its Clopper-Pearson interval.
void EstimateFailureRate(Baseline& b) {
  mc::ClopperPearson(b.failures, b.runs, &b.p_lower, &b.p_upper);
  b.p = b.runs > 0 ? static_cast<double>(b.failures) / static_cast<double>(b.runs) : 0.0;
}

/// Random sampling: the campaign's own runs 0 .. budget - 1 (at most the campaign's runs; its
/// Latin hypercube included) into an ordinary store of the campaign, a chunk at a time.
Baseline FlyBaseline(const mc::CampaignSpec& c, const mc::RunContext& ctx, const mc::Requirement& q,
                     const FalsifyOptions& opt) {
  Baseline b;
  b.source = (fs::path(opt.out_dir) / "baseline.db").string();
  mc::WriterLock lock(b.source);
  std::unique_ptr<mc::Store> store;
  if (fs::exists(b.source) && !mc::Store::HoldsNothing(b.source)) {
    store = std::make_unique<mc::Store>(mc::Store::Open(b.source, std::move(lock)));
    const auto meta = store->Meta();
    const auto it = meta.find("config_hash");
    const auto design = meta.find("design");
    if (it == meta.end() || it->second != c.hash ||
        (design != meta.end() && !design->second.empty())) {
      throw mc::StoreError(b.source +
                           " holds other runs than this campaign's own; use a new --out "
                           "directory. wingman never overwrites a store.");
    }
  } else {
    for (const char* suffix : {"", "-wal", "-shm"}) std::remove((b.source + suffix).c_str());
    store = std::make_unique<mc::Store>(
        mc::Store::Create(b.source, mc::CampaignMeta(c, 1, 1), std::move(lock)));
  }
  const long n = std::min(opt.budget, c.runs);
  const int threads = opt.threads > 0 ? opt.threads : omp_get_max_threads();
  const auto t0 = std::chrono::steady_clock::now();
  for (long begin = 0; begin < n; begin += kBaselineChunk) {
    const long end = std::min(n, begin + kBaselineChunk);
    std::vector<mc::RunRecord> recs(static_cast<std::size_t>(end - begin));
    std::vector<long> todo;
    for (long id = begin; id < end; ++id) {
      if (!store->Read(id, &recs[static_cast<std::size_t>(id - begin)])) todo.push_back(id);
    }
    const long batches =
        (static_cast<long>(todo.size()) + mc::kRunsPerBatch - 1) / mc::kRunsPerBatch;
#pragma omp parallel for schedule(dynamic) num_threads(threads)
    for (long k = 0; k < batches; ++k) {
      const std::size_t lo = static_cast<std::size_t>(k) * mc::kRunsPerBatch;
      const std::size_t hi = std::min(todo.size(), lo + mc::kRunsPerBatch);
      const std::vector<long> ids(todo.begin() + static_cast<long>(lo),
                                  todo.begin() + static_cast<long>(hi));
      std::vector<mc::RunRecord> got = mc::ExecuteRuns(c, ctx, ids);
      for (std::size_t i = 0; i < got.size(); ++i) {
        recs[static_cast<std::size_t>(ids[i] - begin)] = std::move(got[i]);
      }
    }
    std::vector<mc::RunRecord> rows;
    for (long id : todo) rows.push_back(recs[static_cast<std::size_t>(id - begin)]);
    if (!rows.empty()) store->Write(rows);
    for (const mc::RunRecord& r : recs) {
      ++b.runs;
      if (mc::Violates(q, ctx.base, r)) {
        if (b.failures == 0) b.first_failure = r.run_id + 1;
        ++b.failures;
      }
    }
    if (opt.progress) {
      std::fprintf(stderr,
                   "falsify: random sampling, %ld/%ld of the campaign's runs, %ld "
                   "failures, %.0f s\n",
                   b.runs, n, b.failures,
                   std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
    }
  }
  EstimateFailureRate(b);
  return b;
}

/// Random sampling read from a store of the campaign's runs (`wingman mc`).
Baseline ReadBaseline(const mc::CampaignSpec& c, const ScenarioSpec& base, const mc::Requirement& q,
                      const std::string& path) {
  Baseline b;
  b.source = path;
  if (!fs::exists(path)) {
    throw FalsifyInputError("--baseline: " + path + ": no such store");
  }
  const mc::Store store = mc::Store::Open(path, true);
  const auto meta = store.Meta();
  const auto hash = meta.find("config_hash");
  const auto design = meta.find("design");
  if (hash == meta.end() || hash->second != c.hash) {
    const auto name = meta.find("campaign_name");
    throw FalsifyInputError("--baseline: " + path + " holds the runs of another campaign (" +
                            (name == meta.end() ? std::string("?") : name->second) +
                            "), expected a store of " + c.file + " (wingman mc)");
  }
  if (design != meta.end() && !design->second.empty()) {
    throw FalsifyInputError("--baseline: " + path + " holds the points of " + design->second +
                            ", expected the campaign's own runs (wingman mc)");
  }
  long position = 0;
  store.ForEach([&](const mc::RunRecord& r) {
    ++position;
    ++b.runs;
    if (mc::Violates(q, base, r)) {
      if (b.failures == 0) b.first_failure = position;
      ++b.failures;
    }
  });
  EstimateFailureRate(b);
  return b;
}

nlohmann::json Finite(double v) {
  return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(v > 0 ? "inf" : "-inf");
}

/// The options that need no campaign: the budget, the method and the top list's length.
void CheckOptions(const FalsifyOptions& opt) {
  if (opt.budget < 1) {
    throw FalsifyInputError("--runs: expected a budget of at least 1 run, got " +
                            std::to_string(opt.budget));
  }
  if (opt.method != "cmaes" && opt.method != "cem") {
    throw FalsifyInputError("--method: expected cmaes or cem, got '" + opt.method + "'");
  }
  if (opt.top < 1) {
    throw FalsifyInputError("--top: expected at least 1, got " + std::to_string(opt.top));
  }
}

/// The top failures' scenario files, failure-<rank>.yaml in `dir` (those of an earlier, other
/// top list removed first), named in `res.top`.
void WriteFailureScenarios(const fs::path& dir, const mc::CampaignSpec& c, const std::string& store,
                           const mc::PointFlyer& flyer, FalsifyResult& res) {
  for (const auto& e : fs::directory_iterator(dir)) {
    const std::string name = e.path().filename().string();
    if (name.rfind("failure-", 0) == 0 && e.path().extension() == ".yaml") fs::remove(e.path());
  }
  for (std::size_t k = 0; k < res.top.size(); ++k) {
    Failure& f = res.top[k];
    f.scenario_file = (dir / ("failure-" + std::to_string(k + 1) + ".yaml")).string();
    WriteText(f.scenario_file,
              "# wingman falsify: run " + std::to_string(f.run) + " of " + store + " (" + c.file +
                  ", " + res.requirement + "), margin " + Num(f.margin) + ", log density " +
                  Num(f.log_density) + ".\n# Fly it: wingman sim " + f.scenario_file +
                  "; check the store: wingman "
                  "replay " +
                  store + " --run " + std::to_string(f.run) + "\n" +
                  mc::SampledScenarioYaml(c, flyer.context().lhs, f.run, {}, f.point));
  }
}

nlohmann::json RestartsJson(const std::vector<Restart>& restarts) {
  nlohmann::json rs = nlohmann::json::array();
  for (const Restart& r : restarts) {
    rs.push_back({{"lambda", r.lambda},
                  {"first_run", r.first_run},
                  {"runs", r.runs},
                  {"generations", r.generations},
                  {"least_margin", Finite(r.best_margin)},
                  {"least_margin_run", r.best_run},
                  {"stop", r.stop}});
  }
  return rs;
}

nlohmann::json TopJson(const std::vector<Failure>& failures) {
  nlohmann::json top = nlohmann::json::array();
  for (std::size_t k = 0; k < failures.size(); ++k) {
    const Failure& f = failures[k];
    top.push_back({{"rank", k + 1},
                   {"run", f.run},
                   {"margin", Finite(f.margin)},
                   {"log_density", f.log_density},
                   {"signature", f.signature},
                   {"scenario", fs::path(f.scenario_file).filename().string()},
                   {"point", f.point},
                   {"drawn", nlohmann::json::parse(f.dispersed_json, nullptr, false)}});
  }
  return top;
}

/// result.json: the search, its restarts, the top failures, every run's margin (of run 0,
/// 1, ...: the report's plot) and the baseline.
nlohmann::json ResultJson(const mc::CampaignSpec& c, const FalsifyOptions& opt,
                          const FalsifyResult& res, const std::string& algorithm, int dims,
                          const std::vector<double>& margins) {
  nlohmann::json j;
  j["command"] = "falsify";
  j["campaign"] = c.file;
  j["campaign_hash"] = c.hash;
  j["requirement"] = {{"index", opt.requirement}, {"text", res.requirement}};
  j["options"] = {{"runs", opt.budget},
                  {"seed", opt.seed},
                  {"top", opt.top},
                  {"algorithm", algorithm},
                  {"dims", dims}};
  j["store"] = "runs.db";
  j["evaluations"] = res.evaluations;
  j["first_failure"] = res.first_failure;
  j["failures"] = res.failures;
  j["typical_log_density"] = res.typical_log_density;
  j["least_margin"] = {{"margin", Finite(res.best_margin)}, {"run", res.best_run}};
  j["restarts"] = RestartsJson(res.restarts);
  j["top"] = TopJson(res.top);
  j["margins"] = nlohmann::json::array();
  for (double m : margins) j["margins"].push_back(Finite(m));
  if (res.has_baseline) {
    const Baseline& b = res.baseline;
    j["baseline"] = {
        {"source",
         b.source == opt.baseline_store ? b.source : fs::path(b.source).filename().string()},
        {"runs", b.runs},
        {"failures", b.failures},
        {"first_failure", b.first_failure},
        {"p", b.p},
        {"p_lower95", b.p_lower},
        {"p_upper95", b.p_upper}};
  }
  return j;
}

}  // namespace

std::string FailureSignature(const mc::Requirement& q, const ScenarioSpec& base,
                             const mc::RunRecord& r) {
  (void)base;
  if (q.metric == "failed") return "failed " + r.status;
  const mc::EventClass* ec = mc::FindEventClass(q.metric);
  if (!ec) return q.metric;
  const mc::EventSelector s = mc::Effective(*ec, q.select);
  std::set<std::string> parts;
  for (const mc::EventRow& e : r.events) {
    if (!mc::Matches(*ec, s, e)) continue;
    parts.insert(e.kind + " " + e.who + (e.object.empty() ? "" : " " + e.object));
  }
  std::string out;
  for (const std::string& p : parts) out += (out.empty() ? "" : ", ") + p;
  return out.empty() ? q.metric : out;
}

bool Distinct(const Failure& a, const Failure& b) {
  if (a.signature != b.signature) return true;
  double sum = 0;
  for (std::size_t i = 0; i < a.point.size() && i < b.point.size(); ++i) {
    sum += (a.point[i] - b.point[i]) * (a.point[i] - b.point[i]);
  }
  const double n = static_cast<double>(std::max<std::size_t>(1, a.point.size()));
  return std::sqrt(sum / n) >= kDistinctRms;
}

mc::Requirement FalsifyRequirement(const mc::CampaignSpec& c, int n) {
  const int count = static_cast<int>(c.requirements.size());
  if (n < 1 || n > count) {
    std::string list;
    for (int i = 0; i < count; ++i) {
      const mc::Requirement& q = c.requirements[static_cast<std::size_t>(i)];
      list += "\n  " + std::to_string(i + 1) + ": " + RequirementText(q) + " (" + q.origin + ")";
    }
    throw FalsifyInputError(
        "--requirement: expected 1.." + std::to_string(count) + " (the requirements of " + c.file +
        " in their order), got " + std::to_string(n) +
        (count ? ":" + list : std::string("; the campaign has no requirements:")));
  }
  const mc::Requirement q = c.requirements[static_cast<std::size_t>(n - 1)];
  // A requirement whose margin is not defined per run is refused here, with its line.
  mc::RunRecord probe;
  probe.status = "ok";
  try {
    (void)mc::Margin(q, mc::SampleRun(c, mc::MakeLatinHypercube(c), 0).scenario, probe);
  } catch (const std::invalid_argument& e) {
    throw FalsifyInputError("--requirement " + std::to_string(n) + ": " + e.what() +
                            "; falsify needs a margin on each run");
  }
  return q;
}

FalsifyResult Falsify(const mc::CampaignSpec& c, const FalsifyOptions& opt) {
  CheckOptions(opt);
  const mc::Requirement q = FalsifyRequirement(c, opt.requirement);
  const int dims = mc::UnitCubeOf(c).dims;
  if (dims == 0) {
    throw FalsifyInputError(c.file +
                            ": the campaign draws nothing (no dispersions, no "
                            "generators): falsify has no point to search");
  }
  if (fs::exists(opt.out_dir) && !fs::is_directory(opt.out_dir)) {
    throw FalsifyInputError("--out: " + opt.out_dir + " is not a directory");
  }
  fs::create_directories(opt.out_dir);
  const fs::path dir(opt.out_dir);

  FalsifyResult res;
  res.requirement = RequirementText(q) + " (" + q.origin + ")";
  mc::PointStoreOptions po;
  po.path = (dir / "runs.db").string();
  po.kind = "falsify";
  const std::string algorithm = opt.method == "cem" ? kCem : kCmaes;
  po.options = algorithm + " requirement=" + std::to_string(opt.requirement) +
               " seed=" + std::to_string(opt.seed);
  po.threads = opt.threads;
  po.progress = false;  // the search's own line
  mc::PointFlyer flyer(c, po);
  Search s(c, q, opt, &flyer);
  if (opt.method == "cem") {
    RunCem(opt, dims, &s, &res.restarts);
  } else {
    RunCmaes(opt, dims, &s, &res.restarts);
  }
  s.Progress(true);
  res.evaluations = s.used_;
  res.flown = flyer.flown();
  res.reused = flyer.reused();
  res.first_failure = s.first_failure_;
  res.failures = static_cast<long>(s.failures_.size());
  res.best_margin = s.best_margin_;
  res.best_run = s.best_run_;
  res.top = TopDistinct(s.failures_, opt.top);
  std::vector<double> typical = s.random_log_density_;
  std::sort(typical.begin(), typical.end());
  res.typical_log_density = typical.empty() ? 0.0 : typical[typical.size() / 2];
  WriteFailureScenarios(dir, c, po.path, flyer, res);

  if (!opt.baseline_store.empty()) {
    res.baseline = ReadBaseline(c, flyer.context().base, q, opt.baseline_store);
    res.has_baseline = true;
  } else if (opt.fly_baseline) {
    res.baseline = FlyBaseline(c, flyer.context(), q, opt);
    res.has_baseline = true;
  }
  WriteText(dir / "result.json",
            ResultJson(c, opt, res, algorithm, dims, s.margins_).dump(2) + "\n");
  return res;
}

}  // namespace wingman::analysis
