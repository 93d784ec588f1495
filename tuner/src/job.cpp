#include "wingman/tune/job.h"

#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <regex>
#include <sstream>

#include "wingman/detail/yaml_reader.h"
#include "wingman/simd.h"

namespace wingman::tune {

using detail::Describe;
using detail::kAny;
using detail::KindHint;
using detail::KindOfText;
using detail::kNonNegative;
using detail::kPositive;
using detail::LineOf;
using detail::LoadYaml;
using detail::Map;
using detail::ReadConfigText;
using detail::RefuseOtherKind;

namespace {

struct MethodInfo {
  Method method;
  const char* name;
};
constexpr MethodInfo kMethods[] = {{Method::kBobyqa, "bobyqa"},
                                   {Method::kCobyla, "cobyla"},
                                   {Method::kNelderMead, "neldermead"},
                                   {Method::kSbplx, "sbplx"},
                                   {Method::kMlslBobyqa, "mlsl_bobyqa"},
                                   {Method::kCeresLm, "ceres_lm"},
                                   {Method::kCeresDogleg, "ceres_dogleg"},
                                   {Method::kAuglagBobyqa, "auglag_bobyqa"},
                                   {Method::kIsres, "isres"},
                                   {Method::kNsga2, "nsga2"},
                                   {Method::kCmaes, "cmaes"},
                                   {Method::kXnes, "xnes"}};

Parameter ReadParameter(Map m) {
  Parameter p;
  p.line = LineOf(m.node());
  p.origin = m.file() + ":" + std::to_string(p.line);
  const auto path = m.OptString("path");
  if (!path || path->empty()) m.Fail(m.node(), m.Key("path"), "missing; expected a scenario key");
  p.path = *path;
  // Bounds beyond 1e9 (in the key's unit) are no gain, radius or position anyone means, and
  // their range overflows the normalised coordinates.
  const detail::Range bound{-1e9, 1e9};
  p.min = m.Required("min", bound);
  p.max = m.Required("max", bound);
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

/// A key path with its list indices written without leading zeros: `a[007].b` -> `a[7].b`,
/// so that two spellings of one key are recognised as the same parameter.
std::string CanonicalPath(const std::string& path) {
  static const std::regex leading_zeros(R"(\[0*(\d))");
  return std::regex_replace(path, leading_zeros, "[$1");
}

/// More parameters than anyone tunes: BOBYQA's first model alone costs 2n + 1 batches.
constexpr std::size_t kMaxParameters = 100;

}  // namespace

const char* MethodName(Method m) {
  for (const MethodInfo& i : kMethods) {
    if (i.method == m) return i.name;
  }
  return "unknown";
}

bool TakesConstraints(Method m) {
  return m == Method::kCobyla || m == Method::kAuglagBobyqa || m == Method::kIsres ||
         m == Method::kNsga2;
}

bool IsPopulationMethod(Method m) {
  return m == Method::kNsga2 || m == Method::kCmaes || m == Method::kXnes;
}

long TrainingEnd(const TuningJob& job) {
  return job.constraints.stages.empty() ? job.training_runs : job.constraints.stages.back();
}

std::vector<RunSet> RunSets(const TuningJob& job) {
  std::vector<RunSet> out{
      {"training", job.campaign.seed, 0, TrainingEnd(job)},
      {"validation", job.campaign.seed, ValidationFirst(job), job.validation_runs}};
  if (job.selection.candidates > 0) {
    out.push_back({"selection", job.selection.seed, 0, job.selection.runs});
  }
  if (job.certification.runs > 0) {
    out.push_back({"certification", job.certification.seed, 0, job.certification.runs});
  }
  return out;
}

bool Disjoint(const std::vector<RunSet>& sets) {
  for (std::size_t i = 0; i < sets.size(); ++i) {
    for (std::size_t j = i + 1; j < sets.size(); ++j) {
      const RunSet &a = sets[i], &b = sets[j];
      if (a.seed == b.seed && a.first < b.first + b.count && b.first < a.first + a.count) {
        return false;
      }
    }
  }
  return true;
}

double ToUnit(const Parameter& p, double value) {
  CheckArithmetic();
  if (p.scale == Scale::kLog) return math::Log(value / p.min) / math::Log(p.max / p.min);
  return (value - p.min) / (p.max - p.min);
}

double FromUnit(const Parameter& p, double u) {
  CheckArithmetic();
  const double x =
      p.scale == Scale::kLog ? p.min * math::Pow(p.max / p.min, u) : p.min + u * (p.max - p.min);
  return std::min(p.max, std::max(p.min, x));  // rounding must not leave the bounds
}

std::vector<mc::Override> Overrides(const TuningJob& job, const std::vector<double>& values) {
  std::vector<mc::Override> out;
  for (std::size_t i = 0; i < job.parameters.size(); ++i) {
    const Parameter& p = job.parameters[i];
    out.push_back({p.path, values[i], p.origin, job.file, p.line,
                   "parameters[" + std::to_string(i) + "].path", ""});
  }
  return out;
}

std::string TunedCampaignYaml(const TuningJob& job, const std::vector<double>& values) {
  YAML::Node root = YAML::Load(job.campaign.text);
  root["name"] = job.campaign.name + "-tuned";
  root["scenario"] =
      std::filesystem::absolute(job.campaign.scenario_file).lexically_normal().string();
  YAML::Node ov = root["overrides"] ? root["overrides"] : YAML::Node(YAML::NodeType::Map);
  for (std::size_t i = 0; i < job.parameters.size(); ++i) ov[job.parameters[i].path] = values[i];
  root["overrides"] = ov;
  YAML::Emitter e;
  e.SetDoublePrecision(17);
  e << root;
  return std::string("# Generated by wingman tune from ") + job.file + " (campaign " +
         job.campaign.file + "): the campaign with the tuned values as overrides.\n" + e.c_str() +
         "\n";
}

namespace {

/// The job's campaign with the tuned values as overrides, flown on a fresh run set: renamed
/// `name`, drawn with `seed` for `runs` runs, under a first line that says what it is.
std::string FreshCampaignYaml(const TuningJob& job, const std::vector<double>& values,
                              const std::string& name, std::uint64_t seed, long runs,
                              const std::string& what) {
  YAML::Node root = YAML::Load(TunedCampaignYaml(job, values));
  root["name"] = name;
  root["seed"] = seed;
  root["runs"] = runs;
  YAML::Emitter e;
  e.SetDoublePrecision(17);
  e << root;
  return std::string("# Generated by wingman tune from ") + job.file + " (campaign " +
         job.campaign.file + "): " + what + ".\n" + e.c_str() + "\n";
}

}  // namespace

std::string SelectionCampaignYaml(const TuningJob& job, const std::vector<double>& values,
                                  int evaluation) {
  return FreshCampaignYaml(
      job, values, job.campaign.name + "-selection-" + std::to_string(evaluation),
      job.selection.seed, job.selection.runs,
      "candidate " + std::to_string(evaluation) + " flown on the selection's fresh runs (seed " +
          std::to_string(job.selection.seed) + ")");
}

std::string CertificationCampaignYaml(const TuningJob& job, const std::vector<double>& values) {
  return FreshCampaignYaml(job, values, job.campaign.name + "-certification",
                           job.certification.seed, job.certification.runs,
                           "the tuned values flown on fresh scenarios (seed " +
                               std::to_string(job.certification.seed) + " instead of " +
                               std::to_string(job.campaign.seed) + ")");
}

namespace {

/// The campaign file a job names (`name`, relative to the job's file `path`).
mc::CampaignSpec LoadJobCampaign(Map& m, const YAML::Node& root, const std::string& path,
                                 const std::string& name) {
  std::filesystem::path cp(name);
  if (cp.is_relative()) cp = std::filesystem::path(path).parent_path() / cp;
  if (!std::filesystem::exists(cp)) {
    m.Fail(root["campaign"], "campaign", "no such file: " + cp.string());
  }
  if (!std::filesystem::is_regular_file(cp)) {
    m.Fail(root["campaign"], "campaign", "expected a regular file, got '" + cp.string() + "'");
  }
  const std::string kind =
      KindOfText(ReadConfigText(cp.string(), path, LineOf(root["campaign"]), "campaign"));
  if (!kind.empty() && kind != "a campaign") {
    m.Fail(root["campaign"], "campaign",
           "'" + cp.string() + "' is " + kind + " file, not a campaign (" + KindHint(kind) + ")");
  }
  return mc::LoadCampaign(cp.lexically_normal().string());
}

/// `constraints:`: the campaign's requirements and the racing stages.
void ReadConstraints(Map& c, TuningJob* out) {
  TuningJob& job = *out;
  const auto req = c.OptString("requirements");
  if (!req || *req != "campaign") {
    c.Fail(c.node(), c.Key("requirements"),
           "expected 'campaign' (the campaign's requirements are the constraints; a job with "
           "other requirements names a campaign file that has them)");
  }
  if (job.campaign.requirements.empty()) {
    c.Fail(c.node(), c.Key("requirements"),
           "the campaign " + job.campaign.file + " has no requirements to constrain");
  }
  job.constraints.requirements = job.campaign.requirements;
  job.constraints.source = "campaign";
  std::vector<long>& st = job.constraints.stages;
  if (const YAML::Node s = c.Raw("stages")) {
    if (!s.IsSequence() || s.size() == 0 || s.size() > 16) {
      c.Fail(s, c.Key("stages"),
             "expected a list of 1 to 16 increasing run counts, got " + Describe(s));
    }
    for (std::size_t i = 0; i < s.size(); ++i) {
      const double v = c.ToNumber(s[i], c.Key("stages"), {1, 1e8});
      if (v != std::floor(v) || (!st.empty() && v <= static_cast<double>(st.back()))) {
        c.Fail(s[i], c.Key("stages"),
               "expected increasing whole run counts, got " + detail::Num(v));
      }
      st.push_back(static_cast<long>(v));
    }
    if (st.front() != job.training_runs) {
      c.Fail(s, c.Key("stages"),
             "expected the first stage to be training_runs (" + std::to_string(job.training_runs) +
                 "), got " + std::to_string(st.front()));
    }
  } else {
    for (long n = job.training_runs; st.size() < 3; n *= 8) st.push_back(n);
  }
  c.Finish();
}

/// `selection:` and `certification:`, each a set of fresh runs.
void ReadFreshRunSets(Map& m, const YAML::Node& root, TuningJob* out) {
  TuningJob& job = *out;
  // A set of fresh runs: its seed (default the campaign's + `offset`), never the campaign's.
  auto fresh_seed = [&](Map* c, std::uint64_t offset) {
    const double seed =
        c->Number("seed", static_cast<double>(job.campaign.seed + offset), {0, 9.0e15});
    if (static_cast<std::uint64_t>(seed) == job.campaign.seed) {
      c->Fail(c->node(), c->Key("seed"),
              "expected a seed other than the campaign's (" + std::to_string(job.campaign.seed) +
                  "): its runs would be the training and validation runs again");
    }
    return static_cast<std::uint64_t>(seed);
  };
  if (auto c = m.Sub("selection")) {
    if (job.constraints.requirements.empty()) {
      c->Fail(c->node(), "selection",
              "a selection chooses among the candidates that met every requirement: give "
              "constraints: {requirements: campaign}");
    }
    job.selection.candidates = c->Int("candidates", 3, 1, 100);
    job.selection.runs = c->Int("runs", 10'000, 1, 100'000'000);
    job.selection.seed = fresh_seed(&*c, 2);
    c->Finish();
  }
  if (auto c = m.Sub("certification")) {
    job.certification.runs = c->Int("runs", 10'000, 1, 100'000'000);
    job.certification.seed = fresh_seed(&*c, 1);
    c->Finish();
  }

  if (job.selection.candidates > 0 && job.certification.runs > 0 &&
      job.selection.seed == job.certification.seed) {
    m.Fail(root["selection"], "selection.seed",
           "expected a seed other than the certification's (" +
               std::to_string(job.certification.seed) +
               "): the certification must fly runs the choice never saw");
  }
}

/// `parameters:`, each path tuned once.
void ReadParameters(const YAML::Node& ps, const std::string& path, TuningJob* out) {
  TuningJob& job = *out;
  std::map<std::string, std::size_t> tuned;  // canonical path -> parameter
  for (std::size_t i = 0; i < ps.size(); ++i) {
    job.parameters.push_back(
        ReadParameter(Map(path, ps[i], "parameters[" + std::to_string(i) + "]")));
    const auto [at, fresh] = tuned.emplace(CanonicalPath(job.parameters[i].path), i);
    if (!fresh) {
      throw ConfigError(path, LineOf(ps[i]), "parameters[" + std::to_string(i) + "].path",
                        "'" + job.parameters[i].path + "' is already tuned by parameters[" +
                            std::to_string(at->second) + "]");
    }
  }
}

/// `objective:`: the terms' thresholds and weights.
void ReadObjective(Map& o, ObjectiveSpec* out) {
  ObjectiveSpec& x = *out;
  if (o.node().size() == 0) {
    o.Fail(o.node(), "objective",
           "expected at least one term (separation, no_fly, obstacle, formation_error, "
           "time_to_formation); leave objective out for the defaults");
  }
  auto threshold = [&](const char* key, double* below, double* weight) {
    if (auto t = o.Sub(key)) {
      *below = t->Number("below_m", *below, kAny);
      *weight = t->Number("weight", *weight, kNonNegative);
      t->Finish();
    }
  };
  threshold("separation", &x.separation_below_m, &x.separation_weight);
  threshold("no_fly", &x.no_fly_below_m, &x.no_fly_weight);
  threshold("obstacle", &x.obstacle_below_m, &x.obstacle_weight);
  if (auto t = o.Sub("formation_error")) {
    x.formation_error_weight = t->Number("weight", x.formation_error_weight, kNonNegative);
    t->Finish();
  }
  if (auto t = o.Sub("time_to_formation")) {
    x.time_weight = t->Number("weight", x.time_weight, kNonNegative);
    x.not_reached_s = t->Number("not_reached_s", x.not_reached_s, kNonNegative);
    t->Finish();
  }
  if (o.Raw("failure")) {
    o.Fail(o.node()["failure"], "objective.failure",
           "no longer a term: a run whose status is not ok scores as the worst run of its "
           "batch in every term; bound failures with the campaign's `failed` requirement "
           "(constraints: {requirements: campaign})");
  }
  o.Finish();
  if (x.separation_weight == 0 && x.no_fly_weight == 0 && x.obstacle_weight == 0 &&
      x.formation_error_weight == 0 && x.time_weight == 0) {
    o.Fail(o.node(), "objective",
           "every weight is 0: the objective would be 0 for every candidate");
  }
}

/// `optimizer:`: the method and its budgets.
void ReadOptimizer(Map& o, OptimizerSpec* out) {
  OptimizerSpec& x = *out;
  std::vector<std::string> names;
  for (const MethodInfo& i : kMethods) names.push_back(i.name);
  const std::string method = o.Choice("method", MethodName(x.method), names);
  for (const MethodInfo& i : kMethods) {
    if (method == i.name) x.method = i.method;
  }
  x.max_evaluations = o.Int("max_evaluations", x.max_evaluations, 1, 10'000'000);
  // Below a second the budget ends before the first batch of runs does.
  x.max_time_s = o.Number("max_time_s", x.max_time_s, {1, 1e7});
  x.xtol = o.Number("xtol", x.xtol, {0, 1, true, false});
  x.ftol_rel = o.Number("ftol_rel", x.ftol_rel, kNonNegative);
  x.initial_step = o.Number("initial_step", x.initial_step, {0, 1, true, false});
  x.difference_step = o.Number("difference_step", x.difference_step, {0, 0.5, true, false});
  x.max_runs = static_cast<long>(o.Number("max_runs", 0, {0, 1e12}));
  x.population = o.Int("population", x.population, 5, 100'000);
  if (x.method == Method::kNsga2 && x.population % 4 != 0) {
    o.Fail(o.node(), o.Key("population"),
           "expected a multiple of 4 for nsga2 (its tournament takes them in fours), got " +
               std::to_string(x.population));
  }
  o.Finish();
}

/// Every parameter must fit the scenario at its initial value and at both bounds, be a number
/// the scenario reads as one and be used by the formation law: a located error now rather than
/// an optimisation of failed runs. All initial values first (one sample).
void CheckParameters(const TuningJob& job, const std::string& path) {
  const mc::LatinHypercube lhs = mc::MakeLatinHypercube(job.campaign);
  std::vector<double> init;
  for (const Parameter& p : job.parameters) init.push_back(p.initial);
  auto sample = [&](std::size_t i, double v, const std::string& as_text) {
    std::vector<mc::Override> o = Overrides(job, init);
    o[i].value = v;
    o[i].text = as_text;
    return mc::SampleRun(job.campaign, lhs, 0, o);
  };
  auto fail = [&](std::size_t i, const std::string& msg) {
    throw ConfigError(path, job.parameters[i].line, "parameters[" + std::to_string(i) + "].path",
                      msg);
  };
  auto check = [&](std::size_t i, double v) {
    try {
      return sample(i, v, "");
    } catch (const ConfigError& e) {
      // The error names the parameter whose value the scenario refused, when it was one.
      for (std::size_t j = 0; j < job.parameters.size(); ++j) {
        if (e.file() == path && e.key() == "parameters[" + std::to_string(j) + "].path") {
          fail(j, "setting '" + job.parameters[j].path + "' to " +
                      detail::Num(j == i ? v : init[j]) +
                      " makes run 0's scenario invalid: " + e.message());
        }
      }
      fail(i, "setting '" + job.parameters[i].path + "' to " + detail::Num(v) +
                  " makes run 0's scenario invalid: " + e.what());
      throw;  // not reached: fail throws
    }
  };
  const ScenarioSpec run0 = check(0, init[0]).scenario;
  bool law_dispersed = false;
  for (const mc::Dispersion& d : job.campaign.dispersions) {
    law_dispersed |= d.path == "formation_law";
  }
  for (std::size_t i = 0; i < job.parameters.size(); ++i) {
    const Parameter& p = job.parameters[i];
    const std::string canonical = CanonicalPath(p.path);
    if (run0.law == FormationLaw::kPid && !law_dispersed &&
        (canonical == "apf" || canonical.rfind("apf.", 0) == 0)) {
      fail(i, "'" + p.path + "' is not used by formation_law: pid (the law of " +
                  job.campaign.scenario_file + "): tuning it would change nothing");
    }
    bool text_accepted = true;
    try {
      (void)sample(i, p.initial, "not-a-number");
    } catch (const ConfigError&) {
      text_accepted = false;
    }
    if (text_accepted) {
      fail(i, "expected a numeric scenario key, got '" + p.path +
                  "', which the scenario reads as text");
    }
    (void)check(i, p.min);
    (void)check(i, p.max);
  }
}

/// Reads a job from its text; its campaign is `given` or, when null, the file it names.
TuningJob ReadJob(const std::string& text, const std::string& path, const mc::CampaignSpec* given) {
  const YAML::Node root = LoadYaml(text, path);
  if (!root || !root.IsMap()) throw ConfigError(path, 0, "", "expected a mapping");
  RefuseOtherKind(root, path, "a tuning job");
  Map m(path, root, "");
  TuningJob job;
  job.file = path;
  job.name = m.OptName("name").value_or(std::filesystem::path(path).stem().string());
  (void)m.OptString("description");
  const auto campaign = m.OptString("campaign");
  if (!campaign) m.Fail(root, "campaign", "missing; expected the path of a campaign file");
  // Cheap checks first: the parameter list's shape before the campaign is read.
  const YAML::Node ps = m.Raw("parameters");
  if (!ps || !ps.IsSequence() || ps.size() == 0) {
    m.Fail(ps ? ps : root, "parameters",
           "expected a non-empty list of {path, min, max}, got " + Describe(ps));
  }
  if (ps.size() > kMaxParameters) {
    m.Fail(ps, "parameters",
           "expected at most " + std::to_string(kMaxParameters) + " parameters, got " +
               std::to_string(ps.size()));
  }
  job.campaign = given ? *given : LoadJobCampaign(m, root, path, *campaign);
  job.training_runs = m.Int("training_runs", 0, 1, 1'000'000);
  if (job.training_runs == 0) m.Fail(root, "training_runs", "missing; expected an integer >= 1");
  // Validation on runs the optimiser never saw is the point of the tuner's result.
  job.validation_runs = m.Int("validation_runs", 0, 1, 1'000'000);
  if (job.validation_runs == 0) {
    m.Fail(root, "validation_runs",
           "missing; expected an integer >= 1 (runs the tuned gains are "
           "checked on, never used for tuning)");
  }
  if (auto c = m.Sub("constraints")) ReadConstraints(*c, &job);
  if (TrainingEnd(job) + job.validation_runs > job.campaign.runs) {
    m.Fail(root["training_runs"], "training_runs",
           "the training runs (racing stages included: " + std::to_string(TrainingEnd(job)) +
               ") + validation_runs = " + std::to_string(TrainingEnd(job) + job.validation_runs) +
               " exceed the " + std::to_string(job.campaign.runs) + " runs of " +
               job.campaign.file + " (the batches are its run ids)");
  }
  ReadFreshRunSets(m, root, &job);
  ReadParameters(ps, path, &job);
  if (auto o = m.Sub("objective")) ReadObjective(*o, &job.objective);
  if (auto o = m.Sub("optimizer")) ReadOptimizer(*o, &job.optimizer);
  if (!job.constraints.requirements.empty() && !TakesConstraints(job.optimizer.method)) {
    const YAML::Node at = root["optimizer"] ? root["optimizer"] : root["constraints"];
    m.Fail(at, "optimizer.method",
           std::string("expected cobyla, auglag_bobyqa, isres or nsga2 with constraints (") +
               MethodName(job.optimizer.method) + " takes none)");
  }
  m.Finish();
  job.hash = mc::Fnv1a64(text + "\n" + job.campaign.hash);

  CheckParameters(job, path);
  return job;
}

}  // namespace

TuningJob LoadTuningJob(const std::string& path) {
  return ReadJob(detail::ReadConfigText(path, path, 0, ""), path, nullptr);
}

TuningJob ParseTuningJob(const std::string& text, const std::string& file,
                         const mc::CampaignSpec& campaign) {
  return ReadJob(text, file, &campaign);
}

}  // namespace wingman::tune
