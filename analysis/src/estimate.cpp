#include "wingman/analysis/estimate.h"

#include <algorithm>
#include <boost/math/special_functions/erf.hpp>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>
#include <numeric>
#include <sstream>
#include <stdexcept>

#include "wingman/math.h"
#include "wingman/mc/design.h"
#include "wingman/mc/stats.h"
#include "wingman/random.h"

namespace wingman::analysis {
namespace {

using Clock = std::chrono::steady_clock;
constexpr double kInf = std::numeric_limits<double>::infinity();
/// The streams of the estimate's own draws (keyed by (seed, index)): apart from every stream
/// a run uses (wingman/random.h), so that a point never shares bits with its disturbances.
constexpr std::uint64_t kStreamLevel0 = 0x657374'0000ULL;  // level 0's point i: key (seed, i)
constexpr std::uint64_t kStreamChain = 0x657374'0001ULL;   // level k's chain j: key (seed, k<<32|j)
/// Runs flown per Fly call in crude sampling: records are reduced to margins block by block.
constexpr long kCrudeBlock = 4096;

/// The standard normal CDF (SLEEF's erfc, wingman/math.h: the same bits on any libm) and its
/// inverse (Boost.Math's erf_inv, as the campaign's normal dispersions use it).
double Phi(double z) { return 0.5 * math::Erfc(-z / std::sqrt(2.0)); }
double PhiInv(double u) { return std::sqrt(2.0) * boost::math::erf_inv(2.0 * u - 1.0); }

/// The cube point of a normal-space point: Phi per coordinate, kept inside (0, 1).
std::vector<double> ToUnit(const std::vector<double>& z) {
  std::vector<double> u(z.size());
  for (std::size_t i = 0; i < z.size(); ++i) {
    u[i] = std::clamp(Phi(z[i]), std::numeric_limits<double>::min(), std::nextafter(1.0, 0.0));
  }
  return u;
}

/// One sample of a level: its normal-space point, its stored margin and the run that gave it.
struct State {
  std::vector<double> z;
  double g{0};
  long run{0};
};

class Progress {
 public:
  explicit Progress(bool on) : on_(on), t0_(Clock::now()), last_(t0_) {}
  double Seconds() const { return std::chrono::duration<double>(Clock::now() - t0_).count(); }
  /// A heartbeat within a level, at most every 5 s.
  void Tick(const std::string& text) {
    if (!on_) return;
    const auto now = Clock::now();
    if (std::chrono::duration<double>(now - last_).count() < 5.0) return;
    last_ = now;
    std::fprintf(stderr, "estimate: %s, %.0f s\n", text.c_str(), Seconds());
  }
  void Line(const std::string& text) {
    if (!on_) return;
    last_ = Clock::now();
    std::fprintf(stderr, "estimate: %s, %.0f s\n", text.c_str(), Seconds());
  }

 private:
  bool on_;
  Clock::time_point t0_, last_;
};

std::string Num(double v, int digits = 4) {
  std::ostringstream s;
  s.precision(digits);
  s << v;
  return s.str();
}

std::vector<double> Margins(const mc::PointFlyer& f, const mc::Requirement& q,
                            const std::vector<mc::RunRecord>& recs) {
  std::vector<double> g(recs.size());
  for (std::size_t i = 0; i < recs.size(); ++i) g[i] = mc::Margin(q, f.context().base, recs[i]);
  return g;
}

/// Au & Beck (2001), the CoV of a level's estimate: the correlation factor gamma of a level's
/// indicator I[j][t] (chain j, step t; Nc chains of Ns states) with mean p.
double Gamma(const std::vector<std::vector<char>>& ind, double p) {
  const long nc = static_cast<long>(ind.size());
  const long ns = nc ? static_cast<long>(ind[0].size()) : 0;
  const double r0 = p * (1.0 - p);
  if (r0 <= 0.0) return 0.0;
  double gamma = 0;
  for (long tau = 1; tau < ns; ++tau) {
    double sum = 0;
    for (const auto& chain : ind) {
      for (long t = 0; t + tau < ns; ++t) sum += chain[t] && chain[t + tau] ? 1.0 : 0.0;
    }
    const double r = sum / static_cast<double>(nc * (ns - tau)) - p * p;
    gamma += 2.0 * (1.0 - static_cast<double>(tau) / static_cast<double>(ns)) * (r / r0);
  }
  return gamma;
}

EstimateResult Crude(mc::PointFlyer& f, const mc::Requirement& q, const EstimateOptions& o) {
  EstimateResult res;
  const int d = f.cube().dims;
  Progress progress(o.progress);
  for (long first = 0; first < o.runs; first += kCrudeBlock) {
    const long n = std::min(kCrudeBlock, o.runs - first);
    std::vector<std::vector<double>> pts(static_cast<std::size_t>(n));
    for (long i = 0; i < n; ++i) {
      RandomStream rs(o.seed, static_cast<std::uint64_t>(first + i), kStreamLevel0);
      for (int k = 0; k < d; ++k) pts[static_cast<std::size_t>(i)].push_back(rs.UniformOpen());
    }
    const std::vector<double> g = Margins(f, q, f.Fly(first, pts, "estimate crude"));
    for (double m : g) res.failures += !(m > 0.0);
    res.runs = first + n;
    progress.Line("crude " + std::to_string(res.runs) + "/" + std::to_string(o.runs) + " runs, " +
                  std::to_string(res.failures) + " with margin <= 0");
  }
  const double n = static_cast<double>(o.runs), k = static_cast<double>(res.failures);
  res.probability = k / n;
  res.cov = res.failures > 0 ? std::sqrt((1.0 - res.probability) / (res.probability * n)) : kInf;
  mc::ClopperPearson(res.failures, o.runs, &res.lower95, &res.upper95);
  EstimateLevel l;
  l.threshold = 0;
  l.conditional = res.probability;
  l.samples = o.runs;
  l.runs = o.runs;
  l.acceptance = 1;
  l.cov = res.cov;
  res.levels.push_back(l);
  return res;
}

/// Subset simulation (Au & Beck 2001) of the event margin <= 0: N samples a level; the p0 N
/// smallest margins bound the next level's region and seed its chains.
class SubsetSimulation {
 public:
  SubsetSimulation(mc::PointFlyer& flyer, const mc::Requirement& q, const EstimateOptions& o)
      : f_(flyer),
        q_(q),
        o_(o),
        d_(flyer.cube().dims),
        n_(o.runs),
        nc_(std::lround(o.p0 * static_cast<double>(o.runs))),
        ns_(n_ / nc_),
        lambda_(o.proposal_scale),
        progress_(o.progress) {}

  EstimateResult Estimate() {
    EstimateResult res;
    std::vector<State> samples = SampleLevel0();
    double previous = kInf;
    double p = 1.0, cov2 = 0.0;
    // Whether the samples are the chains of the level before (for gamma).
    bool chained = false;
    EstimateLevel level;
    level.level = 0;
    level.samples = n_;
    level.runs = n_;
    level.first_run = 0;
    level.acceptance = 1.0;
    for (int k = 0;; ++k) {
      // The level's threshold: the nc-th smallest margin (ties broken by sample order), or the
      // event itself when at least nc samples reach it.
      const std::vector<long> order = ByMargin(samples);
      const double quantile = samples[static_cast<std::size_t>(order[nc_ - 1])].g;
      const bool last = !(quantile > 0.0);
      const double b = last ? 0.0 : quantile;
      if (std::isnan(quantile) || quantile == kInf) {
        throw std::runtime_error(EventLabel(q_) + ": at level " + std::to_string(k) +
                                 ", more than " + Num(100 * (1 - o_.p0)) +
                                 " % of the runs have no finite margin; subset simulation "
                                 "needs a continuous margin (use --method crude)");
      }
      const long below = CountBelow(samples, b, chained, level);
      const double pk = level.conditional;
      p *= pk;
      cov2 += level.cov * level.cov;
      res.levels.push_back(level);
      res.runs += level.runs;
      progress_.Line("level " + std::to_string(k) + ": threshold " + Num(b) + ", conditional " +
                     Num(pk) + " (" + std::to_string(below) + " of " + std::to_string(n_) + "), " +
                     std::to_string(level.runs) + " runs, acceptance " + Num(level.acceptance, 3) +
                     (k > 0 ? ", scale " + Num(level.scale, 3) : std::string()) + ", P " +
                     (last ? "= " : "so far ") + Num(p));
      if (last) {
        res.failures = below;
        break;
      }
      if (!(b < previous)) {
        throw std::runtime_error(
            EventLabel(q_) + ": the margin stops decreasing at " + Num(b) + " (level " +
            std::to_string(k) + ", acceptance " + Num(level.acceptance, 3) +
            "): a plateau of the margin, or chains that no longer move; subset simulation needs "
            "a continuous margin (use --method crude, or more --runs)");
      }
      if (k + 1 > o_.max_levels) {
        res.reached = false;
        break;
      }
      previous = b;
      samples = NextLevel(k + 1, samples, order, b, level);
      chained = true;
    }
    res.probability = res.reached ? p : 0.0;
    res.cov = std::sqrt(cov2);
    if (res.reached) {
      LognormalInterval(res.probability, res.cov, &res.lower95, &res.upper95);
    } else {
      res.lower95 = 0;
      res.upper95 = p;  // the last level's region holds the event
    }
    return res;
  }

 private:
  /// Level k's chains: chain j's state t is states[j * ns + t], drawn from rng[j].
  struct Chains {
    std::vector<State> states;
    std::vector<RandomStream> rng;
    std::vector<double> sd;  ///< the seeds' standard deviation per coordinate
  };

  /// Level 0: N points of the campaign's distribution (uniform in the cube).
  std::vector<State> SampleLevel0() {
    std::vector<State> samples(static_cast<std::size_t>(n_));
    std::vector<std::vector<double>> pts(static_cast<std::size_t>(n_));
    for (long i = 0; i < n_; ++i) {
      RandomStream rs(o_.seed, static_cast<std::uint64_t>(i), kStreamLevel0);
      State& s = samples[static_cast<std::size_t>(i)];
      for (int k = 0; k < d_; ++k) {
        pts[static_cast<std::size_t>(i)].push_back(rs.UniformOpen());
        s.z.push_back(PhiInv(pts[static_cast<std::size_t>(i)].back()));
      }
      s.run = i;
    }
    const std::vector<double> g = Margins(f_, q_, f_.Fly(0, pts, "estimate level 0"));
    for (long i = 0; i < n_; ++i) {
      samples[static_cast<std::size_t>(i)].g = g[static_cast<std::size_t>(i)];
    }
    next_run_ = n_;
    return samples;
  }

  /// The samples' indices from the smallest margin up, ties in sample order.
  std::vector<long> ByMargin(const std::vector<State>& samples) const {
    std::vector<long> order(static_cast<std::size_t>(n_));
    std::iota(order.begin(), order.end(), 0L);
    std::stable_sort(order.begin(), order.end(), [&](long a, long b) {
      return samples[static_cast<std::size_t>(a)].g < samples[static_cast<std::size_t>(b)].g;
    });
    return order;
  }

  /// The samples at or below `b`, and the level's threshold, conditional probability, chain
  /// correlation and CoV into `level`.
  long CountBelow(const std::vector<State>& samples, double b, bool chained,
                  EstimateLevel& level) const {
    long below = 0;
    std::vector<std::vector<char>> ind(chained ? static_cast<std::size_t>(nc_) : 0);
    for (long i = 0; i < n_; ++i) {
      const bool in = !(samples[static_cast<std::size_t>(i)].g > b);
      below += in;
      if (chained) ind[static_cast<std::size_t>(i / ns_)].push_back(in ? 1 : 0);
    }
    level.threshold = b;
    level.conditional = static_cast<double>(below) / static_cast<double>(n_);
    level.gamma = chained ? Gamma(ind, level.conditional) : 0.0;
    const double pk = level.conditional;
    level.cov = std::sqrt((1.0 - pk) / (pk * static_cast<double>(n_)) * (1.0 + level.gamma));
    return below;
  }

  /// Level k: a chain from each of the nc seeds (the smallest margins), ns states each, by the
  /// modified Metropolis algorithm (Au & Beck 2001): per coordinate j, a uniform proposal
  /// around the state, kept with probability min(1, phi(candidate) / phi(state)); the candidate
  /// run is flown (fresh disturbances: a new run id) and taken when its margin is at or below
  /// b, else the chain keeps its state and that state's stored margin. The proposal's spread
  /// adapts (Papaioannou, Betz, Zwirglmaier & Straub 2015, "MCMC algorithms for subset
  /// simulation", adaptive scaling): coordinate j's standard deviation is min(lambda sd_j, 1),
  /// sd_j the seeds' spread in j, and after each step of the nc chains
  /// log lambda += (acceptance - 0.44) / sqrt(step), carried to the next level.
  std::vector<State> NextLevel(int k, const std::vector<State>& samples,
                               const std::vector<long>& order, double b, EstimateLevel& lv) {
    Chains chains = SeedChains(k, samples, order);
    lv = EstimateLevel();
    lv.level = k;
    lv.samples = n_;
    lv.first_run = next_run_;
    long accepted = 0;
    for (long t = 1; t < ns_; ++t) {
      accepted += MetropolisStep(k, t, b, chains, lv);
      progress_.Tick("level " + std::to_string(k) + ": step " + std::to_string(t) + "/" +
                     std::to_string(ns_ - 1) + ", " + std::to_string(lv.runs) + " runs");
    }
    const long proposed = nc_ * (ns_ - 1);
    lv.scale = lambda_;
    lv.acceptance = proposed ? static_cast<double>(accepted) / static_cast<double>(proposed) : 0;
    return std::move(chains.states);
  }

  Chains SeedChains(int k, const std::vector<State>& samples,
                    const std::vector<long>& order) const {
    Chains chains;
    chains.states.resize(static_cast<std::size_t>(n_));
    chains.rng.reserve(static_cast<std::size_t>(nc_));
    std::vector<double> mean(static_cast<std::size_t>(d_), 0.0);
    chains.sd.assign(static_cast<std::size_t>(d_), 0.0);
    for (long j = 0; j < nc_; ++j) {
      const State& seed = samples[static_cast<std::size_t>(order[j])];
      chains.states[static_cast<std::size_t>(j * ns_)] = seed;
      for (int c = 0; c < d_; ++c) {
        mean[static_cast<std::size_t>(c)] +=
            seed.z[static_cast<std::size_t>(c)] / static_cast<double>(nc_);
      }
      chains.rng.emplace_back(o_.seed,
                              (static_cast<std::uint64_t>(k) << 32) | static_cast<std::uint64_t>(j),
                              kStreamChain);
    }
    for (long j = 0; j < nc_; ++j) {
      const State& seed = samples[static_cast<std::size_t>(order[j])];
      for (int c = 0; c < d_; ++c) {
        const double e = seed.z[static_cast<std::size_t>(c)] - mean[static_cast<std::size_t>(c)];
        chains.sd[static_cast<std::size_t>(c)] += e * e / static_cast<double>(nc_ - 1);
      }
    }
    for (double& s : chains.sd) s = std::sqrt(s);
    return chains;
  }

  /// Step t of every chain of level k: propose, fly the chains that moved, take the candidates
  /// at or below b, adapt lambda. Returns the candidates taken.
  long MetropolisStep(int k, long t, double b, Chains& chains, EstimateLevel& lv) {
    std::vector<double> half(static_cast<std::size_t>(d_));
    for (int c = 0; c < d_; ++c) {
      half[static_cast<std::size_t>(c)] =
          std::sqrt(3.0) * std::min(lambda_ * chains.sd[static_cast<std::size_t>(c)], 1.0);
    }
    std::vector<State>& states = chains.states;
    std::vector<std::vector<double>> cand_z, cand_u;
    std::vector<long> which;
    for (long j = 0; j < nc_; ++j) {
      RandomStream& rng = chains.rng[static_cast<std::size_t>(j)];
      const State& cur = states[static_cast<std::size_t>(j * ns_ + t - 1)];
      std::vector<double> z = cur.z;
      bool moved = false;
      for (int c = 0; c < d_; ++c) {
        const double zc = cur.z[static_cast<std::size_t>(c)];
        const double xi = zc + (2.0 * rng.Uniform() - 1.0) * half[static_cast<std::size_t>(c)];
        const double ratio = math::Exp(0.5 * (zc * zc - xi * xi));
        if (rng.Uniform() < ratio) {
          z[static_cast<std::size_t>(c)] = xi;
          moved = true;
        }
      }
      states[static_cast<std::size_t>(j * ns_ + t)] = cur;  // kept unless the candidate is taken
      if (!moved) continue;
      cand_u.push_back(ToUnit(z));
      cand_z.push_back(std::move(z));
      which.push_back(j);
    }
    long taken = 0;
    if (!which.empty()) {
      const std::vector<double> g =
          Margins(f_, q_, f_.Fly(next_run_, cand_u, "estimate level " + std::to_string(k)));
      for (std::size_t i = 0; i < which.size(); ++i) {
        if (!(g[i] <= b)) continue;
        State& s = states[static_cast<std::size_t>(which[i] * ns_ + t)];
        s.z = std::move(cand_z[i]);
        s.g = g[i];
        s.run = next_run_ + static_cast<long>(i);
        ++taken;
      }
    }
    lambda_ *= math::Exp((static_cast<double>(taken) / static_cast<double>(nc_) - 0.44) /
                         std::sqrt(static_cast<double>(t)));
    lambda_ = std::clamp(lambda_, 1e-3, 1e3);
    next_run_ += static_cast<long>(which.size());
    lv.runs += static_cast<long>(which.size());
    return taken;
  }

  mc::PointFlyer& f_;
  const mc::Requirement& q_;
  const EstimateOptions& o_;
  const int d_;
  const long n_;
  const long nc_;  ///< chains (seeds) per level
  const long ns_;  ///< states per chain
  double lambda_;  ///< the proposal's scale, adapted step by step and carried across levels
  long next_run_{0};
  Progress progress_;
};

}  // namespace

std::string RequirementLabel(const mc::Requirement& q) {
  std::string t = q.metric;
  if (const mc::EventClass* ec = mc::FindEventClass(q.metric)) {
    const std::string sel = mc::Effective(*ec, q.select).Text();
    if (!sel.empty()) t += " " + sel;
    return t;
  }
  if (q.metric == "failed") return t;
  if (q.min) t += " >= " + Num(*q.min, 10);
  if (q.max) t += std::string(q.min ? "," : "") + " <= " + Num(*q.max, 10);
  return t;
}

std::string EventLabel(const mc::Requirement& q) {
  if (mc::IsProbability(q.metric)) return RequirementLabel(q);
  std::string t;
  if (q.min) t = q.metric + " <= " + Num(*q.min, 10);
  if (q.max) t += (t.empty() ? "" : " or ") + q.metric + " >= " + Num(*q.max, 10);
  return t;
}

void LognormalInterval(double p, double cov, double* lower, double* upper) {
  const double k = math::Exp(1.96 * std::sqrt(math::Log(1.0 + cov * cov)));
  *lower = p / k;
  *upper = p * k;
}

std::string EstimateKey(const mc::Requirement& q, const EstimateOptions& o) {
  std::ostringstream s;
  s << "estimate " << o.method << " runs " << o.runs << " seed " << o.seed;
  if (o.method == "subset") {
    s << " p0 " << Num(o.p0, 17) << " scale " << Num(o.proposal_scale, 17) << " max_levels "
      << o.max_levels;
  }
  s << " of " << RequirementLabel(q);
  return s.str();
}

EstimateResult Estimate(const mc::CampaignSpec& c, const mc::Requirement& q,
                        const EstimateOptions& o) {
  if (o.method != "subset" && o.method != "crude") {
    throw std::invalid_argument("--method: expected subset or crude, got '" + o.method + "'");
  }
  if (o.method == "subset") {
    if (o.runs < 100 || o.runs % 10 != 0) {
      throw std::invalid_argument(
          "--runs: expected a multiple of 10, at least 100 (the runs per "
          "level; a tenth of them seed the chains), got " +
          std::to_string(o.runs));
    }
  } else if (o.runs < 1) {
    throw std::invalid_argument("--runs: expected at least 1, got " + std::to_string(o.runs));
  }
  if (!(o.p0 > 0 && o.p0 < 0.5)) throw std::invalid_argument("p0: expected in (0, 0.5)");
  if (!mc::IsProbability(q.metric) && mc::MetricIndex(q.metric) == mc::kMetricColumns.size()) {
    throw std::invalid_argument(q.origin + ": '" + q.metric + "' has no value per run");
  }
  mc::PointFlyer f(c, {o.store, "estimate", EstimateKey(q, o), o.threads, false});
  EstimateResult res = o.method == "subset" ? SubsetSimulation(f, q, o).Estimate() : Crude(f, q, o);
  res.method = o.method;
  res.event = EventLabel(q);
  res.flown = f.flown();
  res.reused = f.reused();
  return res;
}

}  // namespace wingman::analysis
