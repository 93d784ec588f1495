#include "wingman/tune/job.h"

#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "wingman/detail/yaml_reader.h"

namespace wingman::tune {

using detail::Describe;
using detail::kAny;
using detail::kNonNegative;
using detail::kPositive;
using detail::LineOf;
using detail::Map;

namespace {

struct MethodInfo {
  Method method;
  const char* name;
};
constexpr MethodInfo kMethods[] = {
    {Method::kBobyqa, "bobyqa"},         {Method::kCobyla, "cobyla"},
    {Method::kNelderMead, "neldermead"}, {Method::kSbplx, "sbplx"},
    {Method::kCeresLm, "ceres_lm"},      {Method::kCeresDogleg, "ceres_dogleg"}};

Parameter ReadParameter(Map m) {
  Parameter p;
  p.origin = m.file() + ":" + std::to_string(LineOf(m.node()));
  const auto path = m.OptString("path");
  if (!path || path->empty()) m.Fail(m.node(), m.Key("path"), "missing; expected a scenario key");
  p.path = *path;
  p.min = m.Required("min", kAny);
  p.max = m.Required("max", kAny);
  if (!(p.max > p.min)) {
    m.Fail(m.node(), m.Key("max"),
           "expected a number above min (" + detail::Num(p.min) + "), got " + detail::Num(p.max));
  }
  p.scale = m.Choice("scale", "linear", {"linear", "log"}) == "log" ? Scale::kLog : Scale::kLinear;
  if (p.scale == Scale::kLog && p.min <= 0) {
    m.Fail(m.node(), m.Key("min"),
           "expected a positive number for a log scale, got " + detail::Num(p.min));
  }
  const double mid = p.scale == Scale::kLog ? std::sqrt(p.min * p.max) : 0.5 * (p.min + p.max);
  p.initial = m.Number("initial", mid, {p.min, p.max});
  m.Finish();
  return p;
}

}  // namespace

const char* MethodName(Method m) {
  for (const MethodInfo& i : kMethods) {
    if (i.method == m) return i.name;
  }
  return "unknown";
}

double ToUnit(const Parameter& p, double value) {
  if (p.scale == Scale::kLog) return std::log(value / p.min) / std::log(p.max / p.min);
  return (value - p.min) / (p.max - p.min);
}

double FromUnit(const Parameter& p, double u) {
  const double x =
      p.scale == Scale::kLog ? p.min * std::pow(p.max / p.min, u) : p.min + u * (p.max - p.min);
  return std::min(p.max, std::max(p.min, x));  // rounding must not leave the bounds
}

std::vector<mc::Override> Overrides(const TuningJob& job, const std::vector<double>& values) {
  std::vector<mc::Override> out;
  for (std::size_t i = 0; i < job.parameters.size(); ++i) {
    out.push_back({job.parameters[i].path, values[i], job.parameters[i].origin});
  }
  return out;
}

TuningJob LoadTuningJob(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw ConfigError(path, 0, "", "cannot read the file");
  std::stringstream buf;
  buf << in.rdbuf();
  YAML::Node root;
  try {
    root = YAML::Load(buf.str());
  } catch (const YAML::Exception& ex) {
    throw ConfigError(path, ex.mark.line >= 0 ? ex.mark.line + 1 : 0, "",
                      "not valid YAML: " + ex.msg);
  }
  if (!root || !root.IsMap()) throw ConfigError(path, 0, "", "expected a mapping");
  Map m(path, root, "");
  TuningJob job;
  job.file = path;
  job.name = m.OptString("name").value_or(std::filesystem::path(path).stem().string());
  (void)m.OptString("description");
  const auto campaign = m.OptString("campaign");
  if (!campaign) m.Fail(root, "campaign", "missing; expected the path of a campaign file");
  std::filesystem::path cp(*campaign);
  if (cp.is_relative()) cp = std::filesystem::path(path).parent_path() / cp;
  if (!std::filesystem::exists(cp)) {
    m.Fail(root["campaign"], "campaign", "no such file: " + cp.string());
  }
  job.campaign = mc::LoadCampaign(cp.lexically_normal().string());
  job.training_runs = m.Int("training_runs", 0, 1, 1'000'000);
  if (job.training_runs == 0) m.Fail(root, "training_runs", "missing; expected an integer >= 1");
  job.validation_runs = m.Int("validation_runs", 0, 0, 1'000'000);
  if (job.training_runs + job.validation_runs > job.campaign.runs) {
    m.Fail(root["training_runs"], "training_runs",
           "training_runs + validation_runs = " +
               std::to_string(job.training_runs + job.validation_runs) + " exceeds the " +
               std::to_string(job.campaign.runs) + " runs of " + job.campaign.file +
               " (the batches are its run ids)");
  }

  const YAML::Node ps = m.Raw("parameters");
  if (!ps || !ps.IsSequence() || ps.size() == 0) {
    m.Fail(ps ? ps : root, "parameters",
           "expected a non-empty list of {path, min, max}, got " + Describe(ps));
  }
  for (std::size_t i = 0; i < ps.size(); ++i) {
    job.parameters.push_back(
        ReadParameter(Map(path, ps[i], "parameters[" + std::to_string(i) + "]")));
    for (std::size_t k = 0; k < i; ++k) {
      if (job.parameters[k].path == job.parameters[i].path) {
        throw ConfigError(path, LineOf(ps[i]), "parameters[" + std::to_string(i) + "].path",
                          "'" + job.parameters[i].path + "' is already tuned by parameters[" +
                              std::to_string(k) + "]");
      }
    }
  }

  if (auto o = m.Sub("objective")) {
    ObjectiveSpec& x = job.objective;
    auto threshold = [&](const char* key, double* below, double* weight) {
      if (auto t = o->Sub(key)) {
        *below = t->Number("below_m", *below, kAny);
        *weight = t->Number("weight", *weight, kNonNegative);
        t->Finish();
      }
    };
    threshold("separation", &x.separation_below_m, &x.separation_weight);
    threshold("no_fly", &x.no_fly_below_m, &x.no_fly_weight);
    threshold("obstacle", &x.obstacle_below_m, &x.obstacle_weight);
    if (auto t = o->Sub("formation_error")) {
      x.formation_error_weight = t->Number("weight", x.formation_error_weight, kNonNegative);
      t->Finish();
    }
    if (auto t = o->Sub("time_to_formation")) {
      x.time_weight = t->Number("weight", x.time_weight, kNonNegative);
      x.not_reached_s = t->Number("not_reached_s", x.not_reached_s, kNonNegative);
      t->Finish();
    }
    if (auto t = o->Sub("failure")) {
      x.failure_residual = t->Number("residual", x.failure_residual, kNonNegative);
      t->Finish();
    }
    o->Finish();
  }

  if (auto o = m.Sub("optimizer")) {
    OptimizerSpec& x = job.optimizer;
    std::vector<std::string> names;
    for (const MethodInfo& i : kMethods) names.push_back(i.name);
    const std::string method = o->Choice("method", MethodName(x.method), names);
    for (const MethodInfo& i : kMethods) {
      if (method == i.name) x.method = i.method;
    }
    x.max_evaluations = o->Int("max_evaluations", x.max_evaluations, 1, 10'000'000);
    x.max_time_s = o->Number("max_time_s", x.max_time_s, kPositive);
    x.xtol = o->Number("xtol", x.xtol, {0, 1, true, false});
    x.ftol_rel = o->Number("ftol_rel", x.ftol_rel, kNonNegative);
    x.initial_step = o->Number("initial_step", x.initial_step, {0, 1, true, false});
    x.difference_step = o->Number("difference_step", x.difference_step, {0, 0.5, true, false});
    o->Finish();
  }
  m.Finish();

  // Every parameter must fit the scenario at its initial value and at both bounds: a located
  // error now rather than an optimisation of failed runs.
  const mc::LatinHypercube lhs = mc::MakeLatinHypercube(job.campaign);
  std::vector<double> init;
  for (const Parameter& p : job.parameters) init.push_back(p.initial);
  for (std::size_t i = 0; i < job.parameters.size(); ++i) {
    const Parameter& p = job.parameters[i];
    for (double v : {p.initial, p.min, p.max}) {
      std::vector<double> values = init;
      values[i] = v;
      try {
        (void)mc::SampleRun(job.campaign, lhs, 0, Overrides(job, values));
      } catch (const ConfigError& e) {
        throw ConfigError(path, std::stoi(p.origin.substr(p.origin.rfind(':') + 1)),
                          "parameters[" + std::to_string(i) + "].path",
                          "setting '" + p.path + "' to " + detail::Num(v) +
                              " makes run 0's scenario invalid: " + e.what());
      }
    }
  }
  return job;
}

}  // namespace wingman::tune
