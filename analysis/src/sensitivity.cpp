#include "wingman/analysis/sensitivity.h"

#include <openturns/Interval.hxx>
#include <openturns/JansenSensitivityAlgorithm.hxx>
#include <openturns/MartinezSensitivityAlgorithm.hxx>
#include <openturns/MauntzKucherenkoSensitivityAlgorithm.hxx>
#include <openturns/RandomGenerator.hxx>
#include <openturns/SaltelliSensitivityAlgorithm.hxx>
#include <openturns/Sample.hxx>
#include <openturns/TBBImplementation.hxx>

#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <memory>

#include "wingman/mc/design.h"
#include "wingman/mc/record.h"
#include "wingman/mc/stats.h"
#include "wingman/random.h"

namespace wingman::analysis {

namespace {

constexpr std::array<SobolEstimator, 4> kEstimators = {
    SobolEstimator::kSaltelli, SobolEstimator::kJansen, SobolEstimator::kMartinez,
    SobolEstimator::kMauntzKucherenko};

/// The Philox streams of the design's matrices (SaltelliDesign).
constexpr std::uint64_t kStreamA = 0, kStreamB = 1;

std::vector<double> Row(std::uint64_t seed, long j, std::uint64_t stream, int dims) {
  RandomStream r(seed, static_cast<std::uint64_t>(j), stream);
  std::vector<double> p(static_cast<std::size_t>(dims));
  for (double& u : p) u = r.UniformOpen();
  return p;
}

/// One estimator's indices and intervals; OpenTURNS' algorithm of that name.
std::vector<SobolIndex> Estimate(SobolEstimator e, const OT::Sample& in, const OT::Sample& out,
                                 long n, const std::vector<std::string>& names,
                                 const SobolOptions& o) {
  const auto size = static_cast<OT::UnsignedInteger>(n);
  std::unique_ptr<OT::SobolIndicesAlgorithmImplementation> alg;
  switch (e) {
    case SobolEstimator::kSaltelli:
      alg = std::make_unique<OT::SaltelliSensitivityAlgorithm>(in, out, size);
      break;
    case SobolEstimator::kJansen:
      alg = std::make_unique<OT::JansenSensitivityAlgorithm>(in, out, size);
      break;
    case SobolEstimator::kMartinez:
      alg = std::make_unique<OT::MartinezSensitivityAlgorithm>(in, out, size);
      break;
    case SobolEstimator::kMauntzKucherenko:
      alg = std::make_unique<OT::MauntzKucherenkoSensitivityAlgorithm>(in, out, size);
      break;
  }
  alg->setConfidenceLevel(o.confidence);
  alg->setUseAsymptoticDistribution(o.bootstrap == 0);
  if (o.bootstrap > 0) {
    alg->setBootstrapSize(static_cast<OT::UnsignedInteger>(o.bootstrap));
    OT::RandomGenerator::SetSeed(static_cast<OT::UnsignedInteger>(o.seed));
  }
  const OT::Point s1 = alg->getFirstOrderIndices(), st = alg->getTotalOrderIndices();
  const OT::Interval i1 = alg->getFirstOrderIndicesInterval();
  const OT::Interval it = alg->getTotalOrderIndicesInterval();
  std::vector<SobolIndex> out_indices;
  for (std::size_t k = 0; k < names.size(); ++k) {
    SobolIndex x;
    x.input = names[k];
    x.first = s1[k];
    x.first_lower = i1.getLowerBound()[k];
    x.first_upper = i1.getUpperBound()[k];
    x.total = st[k];
    x.total_lower = it.getLowerBound()[k];
    x.total_upper = it.getUpperBound()[k];
    out_indices.push_back(x);
  }
  return out_indices;
}

}  // namespace

std::vector<SobolInput> SobolInputsOf(const mc::UnitCube& cube) {
  std::vector<SobolInput> in;
  for (const mc::UnitGroup& g : cube.groups) in.push_back({g.name, g.offset, g.size, false});
  in.push_back({"disturbances", 0, 0, true});
  return in;
}

SaltelliDesign MakeSaltelliDesign(long n, int dims, std::vector<SobolInput> inputs,
                                  std::uint64_t seed) {
  if (n < 2) throw std::invalid_argument("a Saltelli design needs N >= 2 base rows");
  for (const SobolInput& i : inputs) {
    if (i.offset < 0 || i.size < 0 || i.offset + i.size > dims) {
      throw std::invalid_argument("input '" + i.name + "' lies outside the unit cube's " +
                                  std::to_string(dims) + " coordinates");
    }
  }
  SaltelliDesign d;
  d.n = n;
  d.dims = dims;
  d.inputs = std::move(inputs);
  for (long j = 0; j < n; ++j) {
    d.a.push_back(Row(seed, j, kStreamA, dims));
    d.b.push_back(Row(seed, j, kStreamB, dims));
  }
  return d;
}

std::vector<double> SaltelliDesign::Mixed(std::size_t i, long j) const {
  std::vector<double> p = a[static_cast<std::size_t>(j)];
  const SobolInput& in = inputs[i];
  for (int k = in.offset; k < in.offset + in.size; ++k) {
    p[static_cast<std::size_t>(k)] = b[static_cast<std::size_t>(j)][static_cast<std::size_t>(k)];
  }
  return p;
}

long SaltelliDesign::MixedRun(std::size_t i, long j) const {
  return inputs[i].disturbance ? n + j : j;
}

const char* EstimatorName(SobolEstimator e) {
  switch (e) {
    case SobolEstimator::kSaltelli:
      return "saltelli";
    case SobolEstimator::kJansen:
      return "jansen";
    case SobolEstimator::kMartinez:
      return "martinez";
    case SobolEstimator::kMauntzKucherenko:
      return "mauntz-kucherenko";
  }
  return "?";
}

SobolEstimator ParseEstimator(const std::string& name) {
  for (SobolEstimator e : kEstimators) {
    if (name == EstimatorName(e)) return e;
  }
  throw std::invalid_argument("'" + name +
                              "' is not an estimator (saltelli, jansen, martinez, "
                              "mauntz-kucherenko)");
}

std::vector<double> EvaluateDesign(
    const SaltelliDesign& d, const std::function<double(const std::vector<double>&, long)>& f) {
  std::vector<double> y;
  y.reserve(static_cast<std::size_t>(d.Runs()));
  for (long j = 0; j < d.n; ++j) y.push_back(f(d.a[static_cast<std::size_t>(j)], j));
  for (long j = 0; j < d.n; ++j) y.push_back(f(d.b[static_cast<std::size_t>(j)], d.n + j));
  for (std::size_t i = 0; i < d.inputs.size(); ++i) {
    for (long j = 0; j < d.n; ++j) y.push_back(f(d.Mixed(i, j), d.MixedRun(i, j)));
  }
  return y;
}

SobolEstimate EstimateSobol(const std::vector<double>& y, long n,
                            const std::vector<std::string>& names, const SobolOptions& o) {
  const std::size_t d = names.size();
  if (n < 2 || d == 0 || y.size() != static_cast<std::size_t>(n) * (d + 2)) {
    throw std::invalid_argument("a Saltelli design of N = " + std::to_string(n) + " and " +
                                std::to_string(d) + " inputs has N (d + 2) outputs, not " +
                                std::to_string(y.size()));
  }
  for (std::size_t k = 0; k < y.size(); ++k) {
    if (!std::isfinite(y[k])) {
      throw std::invalid_argument("output " + std::to_string(k) + " is not finite");
    }
  }
  if (!(o.confidence > 0.0 && o.confidence < 1.0) || o.bootstrap < 0) {
    throw std::invalid_argument("a confidence in (0, 1) and a bootstrap size >= 0 are needed");
  }
  SobolEstimate est;
  // The reference mean and variance over A and B, summed in row order.
  const std::size_t m = 2 * static_cast<std::size_t>(n);
  for (std::size_t k = 0; k < m; ++k) est.mean += y[k];
  est.mean /= static_cast<double>(m);
  for (std::size_t k = 0; k < m; ++k) est.variance += (y[k] - est.mean) * (y[k] - est.mean);
  est.variance /= static_cast<double>(m - 1);
  if (!(est.variance > 0.0)) {
    throw std::invalid_argument(
        "the output is the same on every row of A and B (variance 0): "
        "it has no variance to apportion");
  }
  // OpenTURNS sums with TBB's parallel_reduce, whose split (and so rounding) depends on the
  // scheduler: one thread makes its sums serial, the result the same bits on every run.
  OT::TBBImplementation::SetThreadsNumber(1);
  OT::Sample out(y.size(), 1);
  for (std::size_t k = 0; k < y.size(); ++k) out(k, 0) = y[k];
  // The estimators read the outputs only; the input design gives the dimension and the names.
  OT::Sample in(y.size(), d);
  OT::Description desc(d);
  for (std::size_t k = 0; k < d; ++k) desc[k] = names[k];
  in.setDescription(desc);
  try {
    for (SobolEstimator e : kEstimators) {
      est.by_estimator.push_back(Estimate(e, in, out, n, names, o));
    }
  } catch (const OT::Exception& e) {
    throw std::runtime_error(std::string("OpenTURNS: ") + e.what());
  }
  est.indices = est.by_estimator[static_cast<std::size_t>(o.first)];
  const std::vector<SobolIndex>& total = est.by_estimator[static_cast<std::size_t>(o.total)];
  for (std::size_t k = 0; k < d; ++k) {
    est.indices[k].total = total[k].total;
    est.indices[k].total_lower = total[k].total_lower;
    est.indices[k].total_upper = total[k].total_upper;
  }
  return est;
}

namespace {

nlohmann::json IndicesJson(const std::vector<SobolIndex>& v, const std::vector<SobolInput>* in) {
  nlohmann::json out = nlohmann::json::array();
  for (std::size_t k = 0; k < v.size(); ++k) {
    const SobolIndex& x = v[k];
    nlohmann::json j = {{"input", x.input},
                        {"first", x.first},
                        {"first_lower", x.first_lower},
                        {"first_upper", x.first_upper},
                        {"total", x.total},
                        {"total_lower", x.total_lower},
                        {"total_upper", x.total_upper}};
    if (in) {
      j["coordinates"] = (*in)[k].disturbance
                             ? nlohmann::json("run id")
                             : nlohmann::json::array({(*in)[k].offset, (*in)[k].size});
    }
    out.push_back(j);
  }
  return out;
}

/// Why a row has no Sobol output, or empty when it has one.
std::string Undefined(const mc::RunRecord& r, double v) {
  if (r.status != "ok") return "status " + r.status;
  if (!std::isfinite(v)) return "no finite value";
  return "";
}

/// The output of one run that the indices explain: a metric column, or a requirement's margin.
struct SobolOutput {
  std::optional<mc::Requirement> q;  ///< the requirement whose margin, or none: a metric
  std::size_t col = mc::kMetricColumns.size();
  std::string metric;
  std::string what;  ///< "margin of ..." or the metric's name

  /// Run `r`'s output; a censored metric that the run never reached is infinite.
  double ValueOf(const ScenarioSpec& base, const mc::RunRecord& r) const {
    if (q) return mc::Margin(*q, base, r);
    double value = r.metrics[col];
    if (mc::IsCensored(metric)) {
      const double commanded = r.metrics[mc::MetricIndex("formations_commanded")];
      if (commanded > 0 && r.metrics[mc::MetricIndex("formations_reached")] < commanded) {
        value = std::numeric_limits<double>::infinity();  // censored: no value
      }
    }
    return value;
  }
};

/// --requirement K: the campaign's K-th requirement (counted from 1) or an event class.
mc::Requirement RequirementOf(const mc::CampaignSpec& c, const std::string& k) {
  if (k.find_first_not_of("0123456789") == std::string::npos) {
    const unsigned long i = k.size() > 9 ? 0 : std::stoul(k);
    if (i < 1 || i > c.requirements.size()) {
      throw std::invalid_argument("--requirement " + k + ": " + c.file + " has " +
                                  std::to_string(c.requirements.size()) +
                                  " requirements (K counts them from 1)");
    }
    return c.requirements[i - 1];
  }
  try {
    mc::Requirement q = mc::EventRequirement(k);
    q.origin = "--requirement " + k;
    return q;
  } catch (const std::invalid_argument&) {
    throw std::invalid_argument(
        "--requirement: expected a requirement's number in " + c.file +
        " (from 1) or an event class (collision, separation_below_threshold, nfz_incursion, "
        "obstacle_contact, stalled, envelope_exit, non_finite, formation_unreached, "
        "failed), got '" +
        k + "'");
  }
}

SobolOutput OutputOf(const mc::CampaignSpec& c, const SensitivityOptions& o) {
  SobolOutput out;
  if (!o.requirement.empty()) {
    out.q = RequirementOf(c, o.requirement);
    out.what = "margin of " + out.q->origin;
    (void)mc::Violates(*out.q, {}, mc::RunRecord{});  // a requirement with no value per run throws
    return out;
  }
  out.col = mc::MetricIndex(o.metric);
  if (out.col == mc::kMetricColumns.size()) {
    std::string all;
    for (const char* m : mc::kMetricColumns) all += (all.empty() ? "" : ", ") + std::string(m);
    throw std::invalid_argument("--metric: expected a metric column (" + all + "), got '" +
                                o.metric + "'");
  }
  out.metric = o.metric;
  out.what = o.metric;
  return out;
}

/// The design flown: A and B in runs.db (run ids 0..N-1 and N..2N-1), AB_i in ab-<i>.db at
/// the run ids of its disturbances (a_j = j, or b_j = N + j): a store holds each run id once.
/// Each row's output in design order, the rows without one counted by why.
class DesignFlights {
 public:
  DesignFlights(const mc::CampaignSpec& c, const SensitivityOptions& o, const SobolOutput& output,
                const SaltelliDesign& design)
      : c_(c),
        o_(o),
        output_(output),
        design_(design),
        key_("seed " + std::to_string(o.seed) + " N " + std::to_string(o.n) + " inputs " +
             std::to_string(design.inputs.size())),
        t0_(std::chrono::steady_clock::now()) {
    y.reserve(static_cast<std::size_t>(design.Runs()));
  }

  /// Flies every matrix of the design; throws UndefinedOutput when a row has no output.
  void FlyAll() {
    std::vector<std::vector<double>> ab = design_.a;
    ab.insert(ab.end(), design_.b.begin(), design_.b.end());
    Fly("runs.db", "A B", 0, ab);
    for (std::size_t i = 0; i < design_.inputs.size(); ++i) {
      std::vector<std::vector<double>> pts;
      for (long j = 0; j < o_.n; ++j) pts.push_back(design_.Mixed(i, j));
      const std::string store = "ab-" + std::to_string(i + 1) + ".db";
      Fly(store, "AB_" + std::to_string(i + 1) + " (" + design_.inputs[i].name + ")",
          design_.MixedRun(i, 0), pts);
      stores.push_back(store);
    }
    ThrowIfUndefined();
  }

  std::vector<double> y;
  nlohmann::json stores = nlohmann::json::array();  ///< the AB_i stores
  long flown{0}, reused{0};

 private:
  void Fly(const std::string& store, const std::string& matrix, long first,
           const std::vector<std::vector<double>>& pts) {
    mc::PointFlyer f(c_, {(std::filesystem::path(o_.out) / store).string(), "sensitivity",
                          key_ + " " + matrix, o_.threads, o_.progress});
    const std::vector<mc::RunRecord> recs = f.Fly(first, pts, "sensitivity " + matrix);
    for (const mc::RunRecord& r : recs) {
      const double value = output_.ValueOf(f.context().base, r);
      const std::string why = Undefined(r, value);
      if (!why.empty()) {
        if (undefined_.empty()) first_undefined_ = store + " run " + std::to_string(r.run_id);
        ++undefined_[why];
      }
      y.push_back(value);
    }
    flown += f.flown();
    reused += f.reused();
    if (o_.progress) {
      const double s =
          std::chrono::duration<double>(std::chrono::steady_clock::now() - t0_).count();
      std::fprintf(stderr, "sensitivity: %zu/%ld runs of the design (%ld read back), %.0f s\n",
                   y.size(), design_.Runs(), reused, s);
    }
  }

  void ThrowIfUndefined() const {
    if (undefined_.empty()) return;
    long bad = 0;
    std::string why;
    for (const auto& [w, k] : undefined_) {
      bad += k;
      why += (why.empty() ? "" : ", ") + std::to_string(k) + " " + w;
    }
    throw UndefinedOutput(
        "sensitivity: " + output_.what + " is undefined for " + std::to_string(bad) + " of " +
        std::to_string(design_.Runs()) + " runs of the design (" + why +
        "; the first: " + first_undefined_ + " in " + o_.out +
        "). A Sobol output needs a value on every row, and a row left out breaks the design: "
        "choose a metric every run has, or --requirement K (a requirement's margin). The runs "
        "stay stored: another --metric on the same --out flies nothing again.");
  }

  const mc::CampaignSpec& c_;
  const SensitivityOptions& o_;
  const SobolOutput& output_;
  const SaltelliDesign& design_;
  const std::string key_;  ///< what every store of the design holds runs of
  const std::chrono::steady_clock::time_point t0_;
  std::map<std::string, long> undefined_;  // why -> rows
  std::string first_undefined_;
};

}  // namespace

nlohmann::json RunSensitivity(const mc::CampaignSpec& c, const SensitivityOptions& o) {
  if (o.metric.empty() == o.requirement.empty()) {
    throw std::invalid_argument("give one of --metric M (a metric column) and --requirement K");
  }
  if (o.n < 2 || o.n > 10'000'000) {
    throw std::invalid_argument(
        "--runs: expected N base rows in [2, 10000000] (the design "
        "flies N (d + 2)), got " +
        std::to_string(o.n));
  }
  const SobolOutput output = OutputOf(c, o);
  const mc::UnitCube cube = mc::UnitCubeOf(c);
  const SaltelliDesign design = MakeSaltelliDesign(o.n, cube.dims, SobolInputsOf(cube), o.seed);
  std::vector<std::string> names;
  for (const SobolInput& i : design.inputs) names.push_back(i.name);
  std::filesystem::create_directories(o.out);
  DesignFlights flights(c, o, output, design);
  flights.FlyAll();
  SobolOptions so = o.sobol;
  so.seed = o.seed;
  const SobolEstimate est = EstimateSobol(flights.y, o.n, names, so);
  double sum_first = 0;
  for (const SobolIndex& x : est.indices) sum_first += x.first;
  nlohmann::json by = nlohmann::json::object();
  for (SobolEstimator e : kEstimators) {
    by[EstimatorName(e)] = IndicesJson(est.by_estimator[static_cast<std::size_t>(e)], nullptr);
  }
  const std::optional<mc::Requirement>& q = output.q;
  nlohmann::json out = {
      {"command", "sensitivity"},
      {"campaign", c.name},
      {"campaign_file", c.file},
      {"config_hash", c.hash},
      {"output",
       q ? nlohmann::json{{"kind", "margin"}, {"requirement", q->origin}, {"metric", q->metric}}
         : nlohmann::json{{"kind", "metric"}, {"metric", o.metric}}},
      {"what", output.what},
      {"n", o.n},
      {"runs", design.Runs()},
      {"seed", o.seed},
      {"confidence", so.confidence},
      {"interval", so.bootstrap > 0 ? "bootstrap " + std::to_string(so.bootstrap) : "asymptotic"},
      {"estimators", {{"first", EstimatorName(so.first)}, {"total", EstimatorName(so.total)}}},
      {"mean", est.mean},
      {"variance", est.variance},
      {"sum_first", sum_first},
      {"inputs", IndicesJson(est.indices, &design.inputs)},
      {"by_estimator", by},
      {"stores", {{"A", "runs.db"}, {"B", "runs.db"}, {"AB", flights.stores}}},
  };
  if (o.progress) {
    std::fprintf(stderr, "sensitivity: %ld runs flown, %ld read back from %s\n", flights.flown,
                 flights.reused, o.out.c_str());
  }
  return out;
}

}  // namespace wingman::analysis
