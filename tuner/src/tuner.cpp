#include "wingman/tune/tuner.h"

#include <ceres/ceres.h>
#include <omp.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <exception>
#include <limits>
#include <map>
#include <nlopt.hpp>
#include <stdexcept>

namespace wingman::tune {

namespace {

using Clock = std::chrono::steady_clock;

// Metric column index by name (kMetricColumns is the storage order).
std::size_t Column(const char* name) {
  for (std::size_t i = 0; i < mc::kMetricColumns.size(); ++i) {
    if (std::string(mc::kMetricColumns[i]) == name) return i;
  }
  throw std::logic_error(std::string("no metric column ") + name);
}

double Shortfall(double below, double value) {
  return std::isnan(value) ? 0.0 : std::max(0.0, below - value);  // NaN: no such object
}

}  // namespace

std::array<double, kResidualsPerRun> Residuals(const ObjectiveSpec& o, const mc::RunRecord& r) {
  std::array<double, kResidualsPerRun> out{};
  if (r.status != "ok") {
    out[5] = o.failure_residual;
    return out;
  }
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
#pragma omp parallel for schedule(dynamic, 1) num_threads(threads_)
  for (long k = 0; k < total; ++k) {
    const long c = k / count, run = first + k % count;
    records[static_cast<std::size_t>(k)] =
        mc::ExecuteRun(job_.campaign, ctx_, run, "", overrides[static_cast<std::size_t>(c)]);
  }
  runs_executed_ += total;
  std::vector<BatchResult> out(candidates.size());
  for (std::size_t c = 0; c < candidates.size(); ++c) {
    BatchResult& b = out[c];
    double sum = 0;  // run-id order: the same bits for any thread count
    for (long i = 0; i < count; ++i) {
      mc::RunRecord& r = records[c * static_cast<std::size_t>(count) + static_cast<std::size_t>(i)];
      for (double x : Residuals(job_.objective, r)) {
        b.residuals.push_back(x);
        sum += x * x;
      }
      b.records.push_back(std::move(r));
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

/// Shared state of one optimisation: every evaluation goes through here, in order.
class Run {
 public:
  Run(const TuningJob& job, const Evaluator& ev, const TuneOptions& opt)
      : job_(job), ev_(ev), opt_(opt), t0_(Clock::now()) {}

  std::vector<double> Values(const double* u) const {
    std::vector<double> v;
    for (std::size_t i = 0; i < job_.parameters.size(); ++i) {
      v.push_back(FromUnit(job_.parameters[i], u[i]));
    }
    return v;
  }

  /// Evaluates candidates given in normalised coordinates; records each new one in the
  /// history. A candidate evaluated before (Ceres returns to points it has seen) is answered
  /// from memory: runs are pure, so the answer is the same bits. The records are dropped.
  std::vector<BatchResult> Evaluate(const std::vector<std::vector<double>>& units) {
    std::vector<std::vector<double>> values, missing;
    for (const auto& u : units) {
      values.push_back(Values(u.data()));
      if (!seen_.count(values.back()) &&
          std::find(missing.begin(), missing.end(), values.back()) == missing.end()) {
        missing.push_back(values.back());
      }
    }
    std::vector<BatchResult> fresh = ev_.Evaluate(missing, 0, job_.training_runs);
    const double wall = std::chrono::duration<double>(Clock::now() - t0_).count();
    for (std::size_t c = 0; c < fresh.size(); ++c) {
      HistoryEntry h{static_cast<int>(history_.size()) + 1, missing[c], fresh[c].objective, wall};
      if (history_.empty() || h.objective < best_) best_ = h.objective;
      history_.push_back(h);
      fresh[c].records.clear();
      seen_[missing[c]] = std::move(fresh[c]);
      if (opt_.progress) opt_.progress(h, best_);
    }
    std::vector<BatchResult> out;
    for (const auto& v : values) out.push_back(seen_.at(v));
    return out;
  }

  int evaluations() const { return static_cast<int>(history_.size()); }
  double wall_s() const { return std::chrono::duration<double>(Clock::now() - t0_).count(); }
  std::vector<HistoryEntry>& history() { return history_; }

 private:
  const TuningJob& job_;
  const Evaluator& ev_;
  const TuneOptions& opt_;
  Clock::time_point t0_;
  std::vector<HistoryEntry> history_;
  std::map<std::vector<double>, BatchResult> seen_;  ///< residuals by candidate, ~3 kB each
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

void RunNlopt(const TuningJob& job, Run& run, TuneResult* res) {
  const OptimizerSpec& o = job.optimizer;
  const unsigned n = static_cast<unsigned>(job.parameters.size());
  nlopt::algorithm alg = nlopt::LN_BOBYQA;
  if (o.method == Method::kCobyla) alg = nlopt::LN_COBYLA;
  if (o.method == Method::kNelderMead) alg = nlopt::LN_NELDERMEAD;
  if (o.method == Method::kSbplx) alg = nlopt::LN_SBPLX;
  const bool global = o.method == Method::kMlslBobyqa;
  nlopt::opt opt(global ? nlopt::G_MLSL_LDS : alg, n);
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
  nlopt::opt& tolerant = global ? local : opt;  // MLSL itself stops on the budgets only
  tolerant.set_xtol_abs(o.xtol);
  tolerant.set_ftol_rel(o.ftol_rel);
  tolerant.set_initial_step(step);
  if (global) {
    // The Sobol sequence is deterministic; NLopt's own generator is seeded for the rest.
    nlopt::srand(job.campaign.seed);
    opt.set_local_optimizer(local);
    (void)run.Evaluate({u});  // the initial candidate first: the history's baseline
  }
  // An exception must not cross NLopt's C code (it would come back as "nlopt failure"):
  // keep it, stop NLopt, and rethrow it here.
  struct Context {
    Run* run;
    std::exception_ptr error;
  } ctx{&run, nullptr};
  auto f = [](unsigned dim, const double* x, double*, void* data) -> double {
    Context& c = *static_cast<Context*>(data);
    try {
      return c.run->Evaluate({std::vector<double>(x, x + dim)}).front().objective;
    } catch (...) {
      c.error = std::current_exception();
      throw nlopt::forced_stop();
    }
  };
  opt.set_min_objective(f, &ctx);
  double fmin = 0;
  try {
    const nlopt::result r = opt.optimize(u, fmin);
    res->stop_reason = NloptResultText(r);
    // MLSL has no convergence test of its own: it always ends on a budget.
    res->converged =
        !global && (r == nlopt::FTOL_REACHED || r == nlopt::XTOL_REACHED || r == nlopt::SUCCESS);
  } catch (const nlopt::roundoff_limited&) {
    res->stop_reason = "roundoff limited (converged as far as the objective's noise allows)";
    res->converged = true;
  } catch (const nlopt::forced_stop&) {
    if (ctx.error) std::rethrow_exception(ctx.error);
    throw;
  }
  if (ctx.error) std::rethrow_exception(ctx.error);
}

/// The residuals of the training batch, divided by sqrt(runs) so that Ceres' cost
/// 1/2 sum r^2 is half the objective; Jacobian by forward differences at a fixed normalised
/// step (backwards at the upper bound), all n + 1 candidates in one parallel batch: a grid
/// solver makes the metrics piecewise constant at small scales, so the step must be coarse.
class BatchCost : public ceres::CostFunction {
 public:
  BatchCost(const TuningJob& job, Run& run) : job_(job), run_(run) {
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
    const std::vector<BatchResult> b = run_.Evaluate(units);
    const double scale = 1.0 / std::sqrt(static_cast<double>(job_.training_runs));
    const std::size_t m = b[0].residuals.size();
    for (std::size_t i = 0; i < m; ++i) residuals[i] = scale * b[0].residuals[i];
    if (jac) {
      for (std::size_t i = 0; i < m; ++i) {
        for (std::size_t j = 0; j < n; ++j) {
          jacobians[0][i * n + j] = scale * (b[j + 1].residuals[i] - b[0].residuals[i]) / h[j];
        }
      }
    }
    return true;
  }

 private:
  const TuningJob& job_;
  Run& run_;
};

class EvaluationBudget : public ceres::IterationCallback {
 public:
  EvaluationBudget(const Run& run, int max) : run_(run), max_(max) {}
  ceres::CallbackReturnType operator()(const ceres::IterationSummary&) override {
    if (run_.evaluations() >= max_) {
      hit = true;
      return ceres::SOLVER_TERMINATE_SUCCESSFULLY;
    }
    return ceres::SOLVER_CONTINUE;
  }
  bool hit{false};

 private:
  const Run& run_;
  int max_;
};

void RunCeres(const TuningJob& job, Run& run, TuneResult* res) {
  const OptimizerSpec& o = job.optimizer;
  const int n = static_cast<int>(job.parameters.size());
  std::vector<double> u;
  for (const Parameter& p : job.parameters) u.push_back(ToUnit(p, p.initial));
  ceres::Problem::Options po;
  po.cost_function_ownership = ceres::TAKE_OWNERSHIP;
  ceres::Problem problem(po);
  problem.AddResidualBlock(new BatchCost(job, run), nullptr, u.data());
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
  EvaluationBudget budget(run, o.max_evaluations);
  so.callbacks.push_back(&budget);
  ceres::Solver::Summary summary;
  ceres::Solve(so, &problem, &summary);
  res->converged = summary.termination_type == ceres::CONVERGENCE && !budget.hit;
  res->stop_reason = budget.hit ? "max_evaluations reached (not converged)"
                                : "Ceres: " + summary.message +
                                      (res->converged ? " (converged)" : " (not converged)");
}

}  // namespace

TuneResult Tune(const TuningJob& job, const TuneOptions& opt) {
  const Evaluator ev(job, opt.threads);
  TuneResult res;
  res.method = MethodName(job.optimizer.method);
  Run run(job, ev, opt);
  const bool ceres =
      job.optimizer.method == Method::kCeresLm || job.optimizer.method == Method::kCeresDogleg;
  if (ceres) {
    RunCeres(job, run, &res);
  } else {
    RunNlopt(job, run, &res);
  }
  res.history = run.history();
  res.evaluations = run.evaluations();
  res.wall_s = run.wall_s();
  std::vector<double> init;
  for (const Parameter& p : job.parameters) init.push_back(p.initial);
  std::vector<double> best = init;
  double best_j = std::numeric_limits<double>::infinity();
  for (const HistoryEntry& h : res.history) {  // the earliest of the lowest
    if (h.objective < best_j) {
      best_j = h.objective;
      best = h.values;
    }
  }
  res.initial_training = Assess(job, ev, init, 0, job.training_runs);
  res.best_training = Assess(job, ev, best, 0, job.training_runs);
  res.initial_validation = Assess(job, ev, init, job.training_runs, job.validation_runs);
  res.best_validation = Assess(job, ev, best, job.training_runs, job.validation_runs);
  res.runs_executed = ev.runs_executed();
  return res;
}

}  // namespace wingman::tune
