#include "wingman/tune/tuner.h"

#include <ceres/ceres.h>
#include <omp.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <exception>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <nlopt.hpp>
#include <pagmo/algorithm.hpp>
#include <pagmo/algorithms/cmaes.hpp>
#include <pagmo/algorithms/nsga2.hpp>
#include <pagmo/algorithms/xnes.hpp>
#include <pagmo/batch_evaluators/member_bfe.hpp>
#include <pagmo/bfe.hpp>
#include <pagmo/population.hpp>
#include <pagmo/problem.hpp>
#include <pagmo/utils/multi_objective.hpp>
#include <random>
#include <sstream>
#include <stdexcept>

#include "journal.h"
#include "wingman/mc/store.h"

namespace wingman::tune {

namespace {

using Clock = std::chrono::steady_clock;

// Metric column index by name (kMetricColumns is the storage order).
constexpr std::size_t Column(std::string_view name) {
  const std::size_t i = mc::MetricIndex(name);
  return i < mc::kMetricColumns.size() ? i : throw std::logic_error("no such metric column");
}

double Shortfall(double below, double value) {
  return std::isnan(value) ? 0.0 : std::max(0.0, below - value);  // NaN: no such object
}

}  // namespace

std::array<double, kResidualsPerRun> Residuals(const ObjectiveSpec& o, const mc::RunRecord& r) {
  std::array<double, kResidualsPerRun> out{};
  static const std::size_t sep = Column("min_separation_m"), nfz = Column("no_fly_min_clearance_m"),
                           obs = Column("obstacle_min_clearance_m"),
                           rms = Column("rms_formation_error_m"),
                           commanded = Column("formations_commanded"),
                           reached = Column("formations_reached"),
                           mean_t = Column("time_to_formation_mean_s");
  const auto& m = r.metrics;
  out[0] = o.separation_weight * Shortfall(o.separation_below_m, m[sep]);
  out[1] = o.no_fly_weight * Shortfall(o.no_fly_below_m, m[nfz]);
  out[2] = o.obstacle_weight * Shortfall(o.obstacle_below_m, m[obs]);
  out[3] = std::isnan(m[rms]) ? 0.0 : o.formation_error_weight * m[rms];
  if (m[commanded] > 0) {
    const double n_reached = m[reached];
    const double sum = n_reached > 0 ? m[mean_t] * n_reached : 0.0;
    out[4] = o.time_weight * (sum + (m[commanded] - n_reached) * o.not_reached_s) / m[commanded];
  }
  return out;
}

Evaluator::Evaluator(const TuningJob& job, int threads)
    : job_(job),
      ctx_(mc::MakeRunContext(job.campaign)),
      threads_(threads > 0 ? threads : omp_get_max_threads()) {}

std::vector<BatchResult> Evaluator::Evaluate(const std::vector<std::vector<double>>& candidates,
                                             long first, long count) const {
  const long total = static_cast<long>(candidates.size()) * count;
  std::vector<std::vector<mc::Override>> overrides;
  for (const auto& v : candidates) overrides.push_back(Overrides(job_, v));
  std::vector<mc::RunRecord> records(static_cast<std::size_t>(total));
  // Each candidate's runs in batches flown side by side (mc::ExecuteRuns).
  const long per = (count + mc::kRunsPerBatch - 1) / mc::kRunsPerBatch;
  const long batches = static_cast<long>(candidates.size()) * per;
#pragma omp parallel for schedule(dynamic, 1) num_threads(threads_)
  for (long b = 0; b < batches; ++b) {
    const long c = b / per, i0 = (b % per) * mc::kRunsPerBatch;
    std::vector<long> runs;
    for (long i = i0; i < std::min(count, i0 + mc::kRunsPerBatch); ++i) runs.push_back(first + i);
    std::vector<mc::RunRecord> got =
        mc::ExecuteRuns(job_.campaign, ctx_, runs, overrides[static_cast<std::size_t>(c)]);
    for (std::size_t k = 0; k < got.size(); ++k) {
      records[static_cast<std::size_t>(c * count + i0) + k] = std::move(got[k]);
    }
  }
  runs_executed_ += total;
  std::vector<BatchResult> out(candidates.size());
  for (std::size_t c = 0; c < candidates.size(); ++c) {
    BatchResult& b = out[c];
    std::array<double, kResidualsPerRun> worst{};  // of the batch, term by term
    for (long i = 0; i < count; ++i) {
      mc::RunRecord& r = records[c * static_cast<std::size_t>(count) + static_cast<std::size_t>(i)];
      const auto x = Residuals(job_.objective, r);
      for (int j = 0; j < kResidualsPerRun; ++j) worst[j] = std::max(worst[j], x[j]);
      b.residuals.insert(b.residuals.end(), x.begin(), x.end());
      b.records.push_back(std::move(r));
    }
    double sum = 0;  // run-id order: the same bits for any thread count
    for (long i = 0; i < count; ++i) {
      double* x = b.residuals.data() + i * kResidualsPerRun;
      if (b.records[static_cast<std::size_t>(i)].status != "ok") {
        // A failed run is never better than the worst run of its batch, in any term.
        for (int j = 0; j < kResidualsPerRun; ++j) x[j] = worst[j];
      }
      for (int j = 0; j < kResidualsPerRun; ++j) sum += x[j] * x[j];
    }
    b.objective = sum / static_cast<double>(count);
  }
  return out;
}

Assessment Assess(const TuningJob& job, const Evaluator& ev, const std::vector<double>& values,
                  long first, long count) {
  Assessment a;
  a.values = values;
  if (count == 0) return a;
  BatchResult b = std::move(ev.Evaluate({values}, first, count).front());
  a.objective = b.objective;
  a.stats = mc::ComputeStats(b.records, job.campaign.requirements);
  a.gate = mc::EvaluateRequirements(a.stats, job.campaign.requirements);
  return a;
}

namespace {

/// Thrown from an evaluation when the job's run budget (optimizer.max_runs) is spent.
struct RunBudgetSpent {};

/// One optimisation (a search over candidate gains; "run" is one simulation): every
/// evaluation goes through here, in order.
class Search {
 public:
  Search(const TuningJob& job, const Evaluator& ev, const TuneOptions& opt)
      : job_(job), ev_(ev), opt_(opt), t0_(Clock::now()) {
    if (!opt.journal_path.empty()) OpenJournal();
  }
  ~Search() {
    if (journal_) std::fclose(journal_);
  }
  Search(const Search&) = delete;
  Search& operator=(const Search&) = delete;

  std::vector<double> Values(const double* u) const {
    std::vector<double> v;
    for (std::size_t i = 0; i < job_.parameters.size(); ++i) {
      v.push_back(FromUnit(job_.parameters[i], u[i]));
    }
    return v;
  }

  /// Evaluates candidates given in normalised coordinates; records each new one in the
  /// history (and the journal). A candidate evaluated before (Ceres returns to points it has
  /// seen, NLopt asks for the constraints of the point it just evaluated) is answered from
  /// memory: runs are pure, so the answer is the same bits. With constraints, each new
  /// candidate is raced (docs/TUNING.md). The records are dropped.
  std::vector<const HistoryEntry*> Evaluate(const std::vector<std::vector<double>>& units,
                                            std::vector<const BatchResult*>* batches = nullptr) {
    std::vector<std::vector<double>> values, missing;
    for (const auto& u : units) {
      values.push_back(Values(u.data()));
      if (!seen_.count(values.back()) &&
          std::find(missing.begin(), missing.end(), values.back()) == missing.end()) {
        missing.push_back(values.back());
      }
    }
    // What the journal already answers (in the order the optimiser asks), then the rest.
    std::vector<std::vector<double>> fresh_values;
    for (const auto& v : missing) {
      if (replay_ < journaled_.size()) {
        auto& [h, b] = journaled_[replay_];
        if (h.values != v) {
          throw JournalError(opt_.journal_path + ": evaluation " + std::to_string(h.evaluation) +
                             " was another candidate than this job now asks for (the job, its "
                             "campaign or wingman changed): delete the journal to start afresh");
        }
        ++replay_;
        Record(std::move(h), std::move(b), false);
      } else {
        fresh_values.push_back(v);
      }
    }
    if (!fresh_values.empty()) {
      if (job_.optimizer.max_runs > 0 && runs_ >= job_.optimizer.max_runs) throw RunBudgetSpent{};
      std::vector<BatchResult> fresh = ev_.Evaluate(fresh_values, 0, job_.training_runs);
      for (std::size_t c = 0; c < fresh.size(); ++c) {
        HistoryEntry h;
        h.values = fresh_values[c];
        h.objective = fresh[c].objective;
        h.runs = job_.training_runs;
        if (!job_.constraints.requirements.empty()) Race(fresh[c].records, &h);
        fresh[c].records.clear();
        h.wall_s = resumed_wall_ + std::chrono::duration<double>(Clock::now() - t0_).count();
        Record(std::move(h), std::move(fresh[c]), true);
      }
    }
    std::vector<const HistoryEntry*> out;
    if (batches) batches->clear();
    for (const auto& v : values) {
      const Seen& x = seen_.at(v);
      out.push_back(&history_[x.index]);
      if (batches) batches->push_back(&x.batch);
    }
    return out;
  }

  int evaluations() const { return static_cast<int>(history_.size()); }
  int resumed() const { return resumed_; }
  long resumed_runs() const { return resumed_runs_; }
  long runs() const { return runs_; }
  double wall_s() const {
    return resumed_wall_ + std::chrono::duration<double>(Clock::now() - t0_).count();
  }
  const std::vector<HistoryEntry>& history() const { return history_; }

 private:
  struct Seen {
    std::size_t index;  ///< in history_
    BatchResult batch;  ///< residuals, ~3 kB each
  };

  /// Flies more training runs while some requirement is undecided.
  void Race(std::vector<mc::RunRecord>& records, HistoryEntry* h) const {
    const std::vector<long>& stages = job_.constraints.stages;
    for (std::size_t k = 0;; ++k) {
      const bool last = k + 1 == stages.size();
      h->constraints = Judge(job_.constraints.requirements, records, last);
      h->runs = stages[k];
      bool fails = false, passes = true;
      for (const ConstraintState& c : h->constraints) {
        fails |= c.verdict < 0;
        passes &= c.verdict > 0;
      }
      h->feasible = passes;
      if (fails || passes || last) return;
      BatchResult more =
          std::move(ev_.Evaluate({h->values}, stages[k], stages[k + 1] - stages[k]).front());
      for (auto& r : more.records) records.push_back(std::move(r));
    }
  }

  void Record(HistoryEntry h, BatchResult b, bool fresh) {
    h.evaluation = static_cast<int>(history_.size()) + 1;
    // The objective's two halves (the Pareto front's axes), summed in run-id order.
    const std::size_t runs = b.residuals.size() / kResidualsPerRun;
    double safety = 0, performance = 0;
    for (std::size_t i = 0; i < runs; ++i) {
      const double* x = b.residuals.data() + i * kResidualsPerRun;
      safety += x[0] * x[0] + x[1] * x[1] + x[2] * x[2];
      performance += x[3] * x[3] + x[4] * x[4];
    }
    h.safety = runs ? safety / static_cast<double>(runs) : 0.0;
    h.performance = runs ? performance / static_cast<double>(runs) : 0.0;
    if (history_.empty() || h.objective < best_) best_ = h.objective;
    runs_ += h.runs;
    if (fresh && journal_) {
      const std::string line = JournalLine(h, b) + "\n";
      if (std::fwrite(line.data(), 1, line.size(), journal_) != line.size() ||
          std::fflush(journal_) != 0 || ::fsync(fileno(journal_)) != 0) {
        JournalFault(errno);
      }
    }
    if (!fresh) ++resumed_, resumed_runs_ += h.runs;
    seen_[h.values] = Seen{history_.size(), std::move(b)};
    history_.push_back(std::move(h));
    if (opt_.progress) opt_.progress(history_.back(), best_);
  }

  /// The journal cannot take this evaluation: the tuning stops, its journal keeps every
  /// evaluation before (a torn last line is evaluated again on resume).
  [[noreturn]] void JournalFault(int err) const {
    using Cause = mc::StoreWriteError::Cause;
    const std::string why = std::strerror(err);
    const std::string kept =
        std::to_string(history_.size()) + " evaluations are journaled in " + opt_.journal_path;
    if (err == ENOSPC || err == EDQUOT) {
      throw mc::StoreWriteError(Cause::kDiskFull, "disk full: " + kept +
                                                      "; free space and run the same command "
                                                      "to resume (" +
                                                      why + ")");
    }
    if (err == EROFS) {
      throw mc::StoreWriteError(Cause::kReadOnly, "read-only: " + kept +
                                                      "; make it writable and run the same "
                                                      "command to resume (" +
                                                      why + ")");
    }
    throw mc::StoreWriteError(Cause::kIoError, "I/O error: " + kept +
                                                   "; check the device and run the same "
                                                   "command to resume (" +
                                                   why + ")");
  }

  /// Reads what an earlier process of this job journaled (a torn last line, from a kill in
  /// the middle of a write, is dropped) and opens the journal for appending.
  void OpenJournal() {
    const std::string& path = opt_.journal_path;
    std::string good;  // the intact prefix of the file
    if (std::ifstream in{path}) {
      std::string line;
      std::vector<std::string> lines;
      while (std::getline(in, line)) lines.push_back(line);
      const std::string header = std::string(kJournalMagic) + "\t" + job_.hash;
      if (!lines.empty() && lines[0] != header) {
        throw JournalError(path + ": a journal of another job or campaign (its first line is '" +
                           lines[0].substr(0, 80) + "', this job's would be '" + header +
                           "'): delete it or tune into another --out");
      }
      for (std::size_t i = 1; i < lines.size(); ++i) {
        HistoryEntry h;
        BatchResult b;
        if (!ParseJournalLine(lines[i], &h, &b) ||
            h.evaluation != static_cast<int>(journaled_.size()) + 1) {
          if (i + 1 == lines.size()) break;  // torn by a kill: evaluated again
          throw JournalError(path + ":" + std::to_string(i + 1) +
                             ": damaged journal line (checksum or format): delete the journal "
                             "to start afresh");
        }
        resumed_wall_ = h.wall_s;
        journaled_.emplace_back(std::move(h), std::move(b));
      }
      if (!lines.empty()) {
        good = lines[0] + "\n";
        for (std::size_t i = 0; i < journaled_.size(); ++i) good += lines[i + 1] + "\n";
      }
    }
    if (good.empty()) good = std::string(kJournalMagic) + "\t" + job_.hash + "\n";
    // Rewrite the intact prefix (drops a torn line), then append.
    const std::string tmp = path + ".tmp";
    {
      std::ofstream out(tmp, std::ios::trunc | std::ios::binary);
      out << good;
      out.flush();
      if (!out) throw JournalError("cannot write " + tmp);
    }
    std::filesystem::rename(tmp, path);
    journal_ = std::fopen(path.c_str(), "ab");
    if (!journal_) throw JournalError("cannot open " + path + ": " + std::strerror(errno));
  }

  const TuningJob& job_;
  const Evaluator& ev_;
  const TuneOptions& opt_;
  Clock::time_point t0_;
  std::vector<HistoryEntry> history_;
  std::map<std::vector<double>, Seen> seen_;
  std::vector<std::pair<HistoryEntry, BatchResult>> journaled_;
  std::size_t replay_{0};
  int resumed_{0};
  long resumed_runs_{0};
  long runs_{0};
  double resumed_wall_{0};
  std::FILE* journal_{nullptr};
  double best_{std::numeric_limits<double>::infinity()};
};

const char* NloptResultText(nlopt::result r) {
  switch (r) {
    case nlopt::SUCCESS:
      return "the optimizer's own convergence test (converged)";
    case nlopt::STOPVAL_REACHED:
      return "stopval reached";
    case nlopt::FTOL_REACHED:
      return "ftol_rel reached (converged)";
    case nlopt::XTOL_REACHED:
      return "xtol reached (converged)";
    case nlopt::MAXEVAL_REACHED:
      return "max_evaluations reached (not converged)";
    case nlopt::MAXTIME_REACHED:
      return "max_time_s reached (not converged)";
    default:
      return "stopped";
  }
}

// An exception must not cross NLopt's C code (it would come back as "nlopt failure"): keep
// it, stop NLopt, and rethrow it after.
struct NloptContext {
  Search* search;
  std::exception_ptr error;
  bool budget;
};
struct NloptConstraint {
  NloptContext* ctx;
  std::size_t index;
};

const HistoryEntry& EvaluateOrStop(NloptContext& c, unsigned dim, const double* x) {
  try {
    return *c.search->Evaluate({std::vector<double>(x, x + dim)}).front();
  } catch (const RunBudgetSpent&) {
    c.budget = true;
  } catch (...) {
    c.error = std::current_exception();
  }
  throw nlopt::forced_stop();
}

double NloptObjective(unsigned dim, const double* x, double*, void* data) {
  return EvaluateOrStop(*static_cast<NloptContext*>(data), dim, x).objective;
}

double NloptViolation(unsigned dim, const double* x, double*, void* data) {
  const auto& c = *static_cast<NloptConstraint*>(data);
  return EvaluateOrStop(*c.ctx, dim, x).constraints[c.index].violation;
}

void RunNlopt(const TuningJob& job, Search& search, TuneResult* res) {
  const OptimizerSpec& o = job.optimizer;
  const unsigned n = static_cast<unsigned>(job.parameters.size());
  nlopt::algorithm alg = nlopt::LN_BOBYQA;
  if (o.method == Method::kCobyla) alg = nlopt::LN_COBYLA;
  if (o.method == Method::kNelderMead) alg = nlopt::LN_NELDERMEAD;
  if (o.method == Method::kSbplx) alg = nlopt::LN_SBPLX;
  if (o.method == Method::kMlslBobyqa) alg = nlopt::G_MLSL_LDS;
  if (o.method == Method::kAuglagBobyqa) alg = nlopt::AUGLAG;
  if (o.method == Method::kIsres) alg = nlopt::GN_ISRES;
  // MLSL and the augmented Lagrangian drive a local BOBYQA that carries the tolerances.
  const bool nested = o.method == Method::kMlslBobyqa || o.method == Method::kAuglagBobyqa;
  const bool stochastic = o.method == Method::kMlslBobyqa || o.method == Method::kIsres;
  nlopt::opt opt(alg, n);
  opt.set_lower_bounds(std::vector<double>(n, 0.0));
  opt.set_upper_bounds(std::vector<double>(n, 1.0));
  opt.set_maxeval(o.max_evaluations);
  opt.set_maxtime(o.max_time_s);
  std::vector<double> u;
  for (const Parameter& p : job.parameters) u.push_back(ToUnit(p, p.initial));
  std::vector<double> step(n);
  for (unsigned i = 0; i < n; ++i) {
    // A first step that stays inside the box (BOBYQA needs room on one side).
    step[i] = std::min(o.initial_step, std::max(u[i], 1.0 - u[i]));
  }
  nlopt::opt local(nlopt::LN_BOBYQA, n);
  nlopt::opt& tolerant = nested ? local : opt;
  tolerant.set_xtol_abs(o.xtol);
  tolerant.set_ftol_rel(o.ftol_rel);
  if (o.method != Method::kIsres) tolerant.set_initial_step(step);
  if (o.method == Method::kAuglagBobyqa) {
    opt.set_xtol_abs(o.xtol);
    opt.set_ftol_rel(o.ftol_rel);
  }
  // MLSL's Sobol sequence is deterministic, ISRES is a seeded evolution strategy: NLopt's
  // generator is seeded from the campaign seed.
  if (stochastic) nlopt::srand(job.campaign.seed);
  if (nested) opt.set_local_optimizer(local);
  if (o.method == Method::kMlslBobyqa) (void)search.Evaluate({u});  // the history's baseline
  NloptContext ctx{&search, nullptr, false};
  opt.set_min_objective(NloptObjective, &ctx);
  std::vector<NloptConstraint> constraints;
  for (std::size_t j = 0; j < job.constraints.requirements.size(); ++j) {
    constraints.push_back({&ctx, j});
  }
  for (NloptConstraint& c : constraints) opt.add_inequality_constraint(NloptViolation, &c, 0.0);
  double fmin = 0;
  try {
    const nlopt::result r = opt.optimize(u, fmin);
    res->stop_reason = NloptResultText(r);
    // MLSL and ISRES have no convergence test of their own: they always end on a budget.
    res->converged = !stochastic &&
                     (r == nlopt::FTOL_REACHED || r == nlopt::XTOL_REACHED || r == nlopt::SUCCESS);
  } catch (const nlopt::roundoff_limited&) {
    res->stop_reason = "roundoff limited (converged as far as the objective's noise allows)";
    res->converged = true;
  } catch (const nlopt::forced_stop&) {
    if (ctx.error) std::rethrow_exception(ctx.error);
    if (!ctx.budget) throw;
    res->stop_reason = "max_runs reached (not converged)";
    res->converged = false;
  }
  if (ctx.error) std::rethrow_exception(ctx.error);
}

/// pagmo's view of the job: normalised coordinates, one objective (the job's) or two
/// (safety, performance); the whole population evaluated as one parallel batch through the
/// Search (member_bfe), so that the evaluations and their order do not depend on threads.
struct PagmoProblem {
  Search* search{nullptr};
  std::size_t dim{0};
  unsigned objectives{1};

  [[nodiscard]] pagmo::vector_double fitness(const pagmo::vector_double& x) const {
    return batch_fitness(x);
  }
  [[nodiscard]] pagmo::vector_double batch_fitness(const pagmo::vector_double& dvs) const {
    std::vector<std::vector<double>> units;
    for (std::size_t i = 0; i + dim <= dvs.size(); i += dim) {
      units.emplace_back(dvs.begin() + static_cast<long>(i),
                         dvs.begin() + static_cast<long>(i + dim));
    }
    pagmo::vector_double f;
    for (const HistoryEntry* h : search->Evaluate(units)) {
      if (objectives == 2) {
        f.push_back(h->safety);
        f.push_back(h->performance);
      } else {
        f.push_back(h->objective);
      }
    }
    return f;
  }
  [[nodiscard]] std::pair<pagmo::vector_double, pagmo::vector_double> get_bounds() const {
    return {pagmo::vector_double(dim, 0.0), pagmo::vector_double(dim, 1.0)};
  }
  [[nodiscard]] pagmo::vector_double::size_type get_nobj() const { return objectives; }
  [[nodiscard]] pagmo::thread_safety get_thread_safety() const {
    return pagmo::thread_safety::none;  // the Search is shared: pagmo must not copy it to threads
  }
};

void RunPagmo(const TuningJob& job, Search& search, TuneResult* res) {
  const OptimizerSpec& o = job.optimizer;
  const std::size_t n = job.parameters.size();
  const bool multi = o.method == Method::kNsga2;
  pagmo::problem prob(PagmoProblem{&search, n, multi ? 2u : 1u});
  const auto seed = static_cast<unsigned>(job.campaign.seed & 0xffffffffu);
  const auto size = static_cast<pagmo::population::size_type>(o.population);
  // The initial candidate is individual 0; the rest uniform in the box from the seed. The
  // population is built empty and filled in one batch (the evaluations are the Search's).
  pagmo::population pop(prob, 0u, seed);
  std::mt19937_64 rng(seed);  // the 53 high bits as a double in [0, 1): the same on any libc++
  auto uniform = [&rng]() { return static_cast<double>(rng() >> 11) * 0x1p-53; };
  std::vector<std::vector<double>> xs;
  {
    std::vector<double> u;
    for (const Parameter& p : job.parameters) u.push_back(ToUnit(p, p.initial));
    xs.push_back(u);
  }
  while (xs.size() < size) {
    std::vector<double> u(n);
    for (double& x : u) x = uniform();
    xs.push_back(u);
  }
  std::vector<const HistoryEntry*> first = search.Evaluate(xs);
  for (std::size_t i = 0; i < xs.size(); ++i) {
    pagmo::vector_double f = multi ? pagmo::vector_double{first[i]->safety, first[i]->performance}
                                   : pagmo::vector_double{first[i]->objective};
    pop.push_back(xs[i], f);
  }
  const double sigma0 = std::max(o.initial_step, 0.05);
  pagmo::algorithm algo;
  if (multi) {
    pagmo::nsga2 a(1u, 0.95, 10., 1.0 / static_cast<double>(n), 50., seed);
    a.set_bfe(pagmo::bfe(pagmo::member_bfe{}));
    algo = pagmo::algorithm(a);
  } else if (o.method == Method::kCmaes) {
    pagmo::cmaes a(1u, -1, -1, -1, -1, sigma0, 0, 0, true, true, seed);
    algo = pagmo::algorithm(a);
  } else {
    pagmo::xnes a(1u, -1, -1, -1, sigma0, 0, 0, true, true, seed);
    algo = pagmo::algorithm(a);
  }
  // One generation per evolve (the algorithms keep their state between calls: `memory`),
  // so that the budgets are checked between generations.
  res->stop_reason = "max_evaluations reached (not converged)";
  while (search.evaluations() < o.max_evaluations) {
    if (search.wall_s() >= o.max_time_s) {
      res->stop_reason = "max_time_s reached (not converged)";
      break;
    }
    pop = algo.evolve(pop);
  }
  res->converged = false;  // population methods here end on their budgets
}

/// The residuals of the training batch, divided by sqrt(runs) so that Ceres' cost
/// 1/2 sum r^2 is half the objective; Jacobian by forward differences at a fixed normalised
/// step (backwards at the upper bound), all n + 1 candidates in one parallel batch: a grid
/// solver makes the metrics piecewise constant at small scales, so the step must be coarse.
class BatchCost : public ceres::CostFunction {
 public:
  BatchCost(const TuningJob& job, Search& search) : job_(job), search_(search) {
    set_num_residuals(static_cast<int>(job.training_runs) * kResidualsPerRun);
    mutable_parameter_block_sizes()->push_back(static_cast<int>(job.parameters.size()));
  }

  bool Evaluate(double const* const* parameters, double* residuals,
                double** jacobians) const override {
    const std::size_t n = job_.parameters.size();
    const double* u = parameters[0];
    std::vector<std::vector<double>> units{std::vector<double>(u, u + n)};
    const bool jac = jacobians && jacobians[0];
    std::vector<double> h(n, 0.0);
    if (jac) {
      for (std::size_t j = 0; j < n; ++j) {
        h[j] = u[j] + job_.optimizer.difference_step <= 1.0 ? job_.optimizer.difference_step
                                                            : -job_.optimizer.difference_step;
        std::vector<double> x = units[0];
        x[j] += h[j];
        units.push_back(x);
      }
    }
    std::vector<const BatchResult*> b;
    (void)search_.Evaluate(units, &b);
    const double scale = 1.0 / std::sqrt(static_cast<double>(job_.training_runs));
    const std::size_t m = b[0]->residuals.size();
    for (std::size_t i = 0; i < m; ++i) residuals[i] = scale * b[0]->residuals[i];
    if (jac) {
      for (std::size_t i = 0; i < m; ++i) {
        for (std::size_t j = 0; j < n; ++j) {
          jacobians[0][i * n + j] = scale * (b[j + 1]->residuals[i] - b[0]->residuals[i]) / h[j];
        }
      }
    }
    return true;
  }

 private:
  const TuningJob& job_;
  Search& search_;
};

class EvaluationBudget : public ceres::IterationCallback {
 public:
  EvaluationBudget(const Search& search, int max) : search_(search), max_(max) {}
  ceres::CallbackReturnType operator()(const ceres::IterationSummary&) override {
    if (search_.evaluations() >= max_) {
      hit = true;
      return ceres::SOLVER_TERMINATE_SUCCESSFULLY;
    }
    return ceres::SOLVER_CONTINUE;
  }
  bool hit{false};

 private:
  const Search& search_;
  int max_;
};

void RunCeres(const TuningJob& job, Search& search, TuneResult* res) {
  const OptimizerSpec& o = job.optimizer;
  const int n = static_cast<int>(job.parameters.size());
  std::vector<double> u;
  for (const Parameter& p : job.parameters) u.push_back(ToUnit(p, p.initial));
  ceres::Problem::Options po;
  po.cost_function_ownership = ceres::TAKE_OWNERSHIP;
  ceres::Problem problem(po);
  problem.AddResidualBlock(new BatchCost(job, search), nullptr, u.data());
  for (int i = 0; i < n; ++i) {
    problem.SetParameterLowerBound(u.data(), i, 0.0);
    problem.SetParameterUpperBound(u.data(), i, 1.0);
  }
  ceres::Solver::Options so;
  so.linear_solver_type = ceres::DENSE_QR;
  so.trust_region_strategy_type =
      o.method == Method::kCeresDogleg ? ceres::DOGLEG : ceres::LEVENBERG_MARQUARDT;
  so.num_threads = 1;  // the batch is parallel; the solver's algebra is tiny
  so.max_num_iterations = o.max_evaluations;
  so.max_solver_time_in_seconds = o.max_time_s;
  so.function_tolerance = o.ftol_rel;
  so.parameter_tolerance = o.xtol;
  so.logging_type = ceres::SILENT;
  so.minimizer_progress_to_stdout = false;
  EvaluationBudget budget(search, o.max_evaluations);
  so.callbacks.push_back(&budget);
  ceres::Solver::Summary summary;
  ceres::Solve(so, &problem, &summary);
  res->converged = summary.termination_type == ceres::CONVERGENCE && !budget.hit;
  res->stop_reason = budget.hit ? "max_evaluations reached (not converged)"
                                : "Ceres: " + summary.message +
                                      (res->converged ? " (converged)" : " (not converged)");
}

}  // namespace

namespace {

/// Flies a generated campaign (`yaml` written to `dir`/`yaml_name`) into `dir`/`db_name`,
/// resuming it when the store exists, and judges it by its requirements.
struct Flown {
  mc::RunnerSummary summary;
  mc::CampaignStats stats;
  std::vector<mc::GateResult> gate;
  bool pass{false};
  std::string store;
};
Flown FlyFresh(const std::string& yaml, const std::string& dir, const std::string& yaml_name,
               const std::string& db_name, int threads) {
  const std::filesystem::path path = std::filesystem::path(dir) / yaml_name;
  {
    std::ofstream out(path, std::ios::trunc);
    out << yaml;
    out.close();
    if (!out) throw mc::OutputFault(path.string(), errno);
  }
  const mc::CampaignSpec spec = mc::LoadCampaign(path.string());
  mc::RunnerOptions ro;
  ro.out_path = (std::filesystem::path(dir) / db_name).string();
  ro.threads = threads;
  ro.progress = false;
  Flown f;
  f.store = ro.out_path;
  f.summary = mc::RunCampaign(spec, ro);
  const mc::Store store = mc::Store::Open(ro.out_path, true);
  f.stats = mc::ComputeStats(store.ReadAll(), spec.requirements);
  f.gate = mc::EvaluateRequirements(f.stats, spec.requirements);
  f.pass = !f.gate.empty();
  for (const mc::GateResult& g : f.gate) f.pass = f.pass && g.pass;
  return f;
}

/// The selection (SelectionSpec): the leading feasible candidates of `pool` by objective (the
/// earliest of equal values), flown in that order on the selection's fresh runs until one meets
/// every requirement there, which is the choice; when none does, the optimiser's `best`. Fills
/// res->selection and res->choice.
const HistoryEntry* Select(const TuningJob& job, const std::vector<const HistoryEntry*>& pool,
                           const TuneOptions& opt, const HistoryEntry* best, TuneResult* res) {
  std::vector<const HistoryEntry*> leading;
  for (const HistoryEntry* h : pool) {
    if (h->feasible) leading.push_back(h);
  }
  std::stable_sort(
      leading.begin(), leading.end(),
      [](const HistoryEntry* a, const HistoryEntry* b) { return a->objective < b->objective; });
  std::vector<const HistoryEntry*> distinct;  // a point the optimiser came back to, once
  for (const HistoryEntry* h : leading) {
    bool seen = false;
    for (const HistoryEntry* d : distinct) seen = seen || d->values == h->values;
    if (!seen && static_cast<int>(distinct.size()) < job.selection.candidates) {
      distinct.push_back(h);
    }
  }
  const HistoryEntry* chosen = nullptr;
  for (const HistoryEntry* h : distinct) {
    const std::string name = "selection-" + std::to_string(h->evaluation);
    if (opt.note) {
      std::ostringstream line;
      line << "selection: evaluation " << h->evaluation << " (objective " << h->objective << ") on "
           << job.selection.runs << " fresh runs (seed " << job.selection.seed << ") into "
           << (std::filesystem::path(opt.selection_dir) / (name + ".db")).string();
      opt.note(line.str());
    }
    const Flown f = FlyFresh(SelectionCampaignYaml(job, h->values, h->evaluation),
                             opt.selection_dir, name + ".yaml", name + ".db", opt.threads);
    res->selection.push_back(
        {h->evaluation, h->objective, h->values, f.store, f.stats, f.gate, f.pass});
    if (f.pass) {  // in rank order: the first that passes is the lowest; the rest need not fly
      chosen = h;
      break;
    }
  }
  const std::string flown = std::to_string(res->selection.size()) +
                            " leading candidates flown on " + std::to_string(job.selection.runs) +
                            " fresh runs (seed " + std::to_string(job.selection.seed) + ")";
  if (chosen) {
    res->choice += "; of the " + flown + ", the lowest objective that met every requirement there";
    return chosen;
  }
  res->choice += "; none of the " + flown + " met every requirement there: the optimiser's best";
  return best;
}

}  // namespace

TuneResult Tune(const TuningJob& job, const TuneOptions& opt) {
  const Evaluator ev(job, opt.threads);
  TuneResult res;
  res.method = MethodName(job.optimizer.method);
  Search search(job, ev, opt);
  const bool ceres =
      job.optimizer.method == Method::kCeresLm || job.optimizer.method == Method::kCeresDogleg;
  try {
    if (ceres) {
      RunCeres(job, search, &res);
    } else if (IsPopulationMethod(job.optimizer.method)) {
      RunPagmo(job, search, &res);
    } else {
      RunNlopt(job, search, &res);
    }
  } catch (const RunBudgetSpent&) {  // from Ceres' cost function
    res.stop_reason = "max_runs reached (not converged)";
    res.converged = false;
  }
  res.history = search.history();
  res.evaluations = search.evaluations();
  res.resumed_evaluations = search.resumed();
  res.wall_s = search.wall_s();
  std::vector<double> init;
  for (const Parameter& p : job.parameters) init.push_back(p.initial);
  // The best: the lowest objective among the candidates that met every constraint (all of
  // them, unconstrained); none feasible: the least total violation, then the lowest
  // objective. The earliest of equals.
  auto excess = [](const HistoryEntry& h) {
    double sum = 0;
    for (const ConstraintState& c : h.constraints) sum += std::max(0.0, c.violation);
    return sum;
  };
  // nsga2: the choice is made among the Pareto front of every candidate evaluated.
  std::vector<const HistoryEntry*> pool;
  if (job.optimizer.method == Method::kNsga2) {
    std::vector<pagmo::vector_double> points;
    for (const HistoryEntry& h : res.history) points.push_back({h.safety, h.performance});
    for (auto i : pagmo::non_dominated_front_2d(points)) pool.push_back(&res.history[i]);
    std::sort(pool.begin(), pool.end(), [](const HistoryEntry* a, const HistoryEntry* b) {
      return a->evaluation < b->evaluation;
    });
    for (const HistoryEntry* h : pool) res.front.push_back(h->evaluation);
  } else {
    for (const HistoryEntry& h : res.history) pool.push_back(&h);
  }
  const HistoryEntry* best = nullptr;
  long feasible = 0;
  for (const HistoryEntry* h : pool) {
    feasible += h->feasible;
    if (h->feasible && (!best || h->objective < best->objective)) best = h;
  }
  res.feasible_found = best != nullptr;
  const std::string among = job.optimizer.method == Method::kNsga2
                                ? std::to_string(pool.size()) + " candidates on the front"
                                : std::to_string(pool.size()) + " candidates evaluated";
  if (best) {
    res.choice = job.constraints.requirements.empty()
                     ? "the lowest objective of the " + among
                     : "the lowest objective of the " + std::to_string(feasible) + " of the " +
                           among + " that met every requirement";
  } else {
    res.choice = "none of the " + among +
                 " met every requirement: the least total violation, then the lowest objective";
    for (const HistoryEntry* h : pool) {
      if (!best || excess(*h) < excess(*best) ||
          (excess(*h) == excess(*best) && h->objective < best->objective)) {
        best = h;
      }
    }
  }
  if (res.feasible_found && job.selection.candidates > 0) {
    best = Select(job, pool, opt, best, &res);
  }
  const std::vector<double> best_values = best ? best->values : init;
  res.best_evaluation = best ? best->evaluation : 0;
  res.initial_training = Assess(job, ev, init, 0, job.training_runs);
  res.best_training = Assess(job, ev, best_values, 0, job.training_runs);
  const long vf = ValidationFirst(job);
  res.initial_validation = Assess(job, ev, init, vf, job.validation_runs);
  res.best_validation = Assess(job, ev, best_values, vf, job.validation_runs);
  // The job's runs, journaled ones included, so that a resumed job reports the same figure.
  res.runs_executed = search.resumed_runs() + ev.runs_executed();
  return res;
}

Certification Certify(const TuningJob& job, const std::vector<double>& values,
                      const std::string& dir, int threads) {
  Certification c;
  c.campaign_yaml = CertificationCampaignYaml(job, values);
  Flown f =
      FlyFresh(c.campaign_yaml, dir, "certification-campaign.yaml", "certification.db", threads);
  c.summary = f.summary;
  c.stats = std::move(f.stats);
  c.gate = std::move(f.gate);
  c.pass = f.pass;
  return c;
}

}  // namespace wingman::tune
