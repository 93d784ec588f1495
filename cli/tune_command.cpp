#include "tune_command.h"

#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iomanip>
#include <iostream>
#include <limits>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <sstream>

#include "json_out.h"
#include "json_stats.h"
#include "store_fault.h"
#include "wingman/tune/tuner.h"

namespace wingman::cli {
namespace {

nlohmann::json ConstraintsJson(const tune::TuningJob& job, const tune::HistoryEntry& h) {
  nlohmann::json out = nlohmann::json::array();
  for (std::size_t i = 0; i < h.constraints.size(); ++i) {
    const tune::ConstraintState& c = h.constraints[i];
    const mc::Requirement& q = job.constraints.requirements[i];
    out.push_back({{"requirement", q.origin},
                   {"metric", q.metric},
                   {"stat", q.stat},
                   {"value", JsonNumber(c.value)},
                   {"violation", c.violation},
                   {"verdict", c.verdict > 0   ? "pass"
                               : c.verdict < 0 ? "fail"
                                               : "undecided"}});
  }
  return out;
}

nlohmann::json AssessmentJson(const tune::Assessment& a) {
  return {{"values", a.values},
          {"objective", a.stats.runs > 0 ? JsonNumber(a.objective) : nullptr},
          {"stats", StatsJson(a.stats)},
          {"requirements", GateJson(a.gate)}};
}

/// "3 of 64 (2 error, 1 stalled)": the runs whose status is not ok.
std::string NotOk(const tune::Assessment& a) {
  long bad = 0;
  std::string what;
  for (const auto& [status, n] : a.stats.statuses) {
    if (status == "ok") continue;
    bad += n;
    what += (what.empty() ? "" : ", ") + std::to_string(n) + " " + status;
  }
  return std::to_string(bad) + " of " + std::to_string(a.stats.runs) +
         (what.empty() ? "" : " (" + what + ")");
}

std::string Gate(const tune::Assessment& a) {
  int pass = 0;
  for (const mc::GateResult& g : a.gate) pass += g.pass;
  return std::to_string(pass) + "/" + std::to_string(a.gate.size());
}

void WriteFile(const std::filesystem::path& p, const std::string& text) {
  std::ofstream out(p, std::ios::trunc);
  out << text;
  out.close();
  if (!out) throw mc::OutputFault(p.string(), errno);
}

nlohmann::json SelectionJson(const tune::TuneResult& r) {
  nlohmann::json out = nlohmann::json::array();
  for (const tune::SelectionEntry& e : r.selection) {
    out.push_back({{"evaluation", e.evaluation},
                   {"objective", JsonNumber(e.objective)},
                   {"values", e.values},
                   {"store", std::filesystem::path(e.store).filename().string()},
                   {"pass", e.pass},
                   {"chosen", e.evaluation == r.best_evaluation},
                   {"requirements", GateJson(e.gate)}});
  }
  return out;
}

/// --fresh: the journal, the certification store and the selection's campaigns and stores
/// (selection-<evaluation>.yaml, .db and its files) of an earlier tuning in `dir`.
void RemoveEarlierTuning(const std::filesystem::path& dir) {
  for (const char* f : {"journal.tsv", "certification.db", "certification.db-wal",
                        "certification.db-shm", "certification.db-journal"}) {
    std::filesystem::remove(dir / f);
  }
  for (const auto& e : std::filesystem::directory_iterator(dir)) {
    if (e.path().filename().string().rfind("selection-", 0) == 0) std::filesystem::remove(e);
  }
}

/// One line an evaluation: its objective and requirements, the runs flown in all, the best
/// candidate that met every requirement so far, and the time left to the job's budgets
/// (evaluations, runs) at the pace so far.
std::function<void(const tune::HistoryEntry&, double)> ProgressLine(const tune::TuningJob& job) {
  struct Tally {
    long runs{0};
    double best_feasible{std::numeric_limits<double>::infinity()};
    int best_feasible_eval{0};
  };
  auto tally = std::make_shared<Tally>();
  const int max_evals = job.optimizer.max_evaluations;
  const long max_runs = job.optimizer.max_runs;
  return [tally, max_evals, max_runs](const tune::HistoryEntry& h, double best) {
    Tally& t = *tally;
    t.runs += h.runs;
    if (h.feasible && h.objective < t.best_feasible) {
      t.best_feasible = h.objective;
      t.best_feasible_eval = h.evaluation;
    }
    std::ostringstream line;
    line << std::setprecision(4) << "eval " << std::setw(4) << h.evaluation << "/" << max_evals
         << "  J " << std::setw(9) << h.objective << "  best " << std::setw(9) << best;
    if (!h.constraints.empty()) {
      int met = 0;
      for (const tune::ConstraintState& c : h.constraints) met += c.verdict > 0;
      line << "  " << met << "/" << h.constraints.size() << " met on " << h.runs << " runs";
      line << "  best feasible ";
      if (t.best_feasible_eval > 0) {
        line << t.best_feasible << " (eval " << t.best_feasible_eval << ")";
      } else {
        line << "none yet";
      }
    }
    line << "  " << t.runs << (max_runs > 0 ? "/" + std::to_string(max_runs) : "") << " runs  "
         << std::fixed << std::setprecision(0) << h.wall_s << " s";
    // The time to the nearer budget at this pace (an upper bound: the optimiser may stop on
    // its tolerances first). Journal lines have no pace of this process.
    if (!h.resumed && h.evaluation > 0 && h.wall_s > 0) {
      double left = (max_evals - h.evaluation) * h.wall_s / h.evaluation;
      if (max_runs > 0 && t.runs > 0) {
        left = std::min(left, (max_runs - t.runs) * h.wall_s / static_cast<double>(t.runs));
      }
      line << ", at most " << std::max(0.0, left / 60.0) << " min left";
    }
    std::cerr << line.str() << (h.resumed ? " (journal)" : "") << "\n";
  };
}

/// The feasibility and constraint states of evaluation `h` into `out`, when the job races
/// constraints.
void AddConstraints(const tune::TuningJob& job, const tune::HistoryEntry& h, nlohmann::json& out) {
  if (h.constraints.empty()) return;
  out["feasible"] = h.feasible;
  out["constraints"] = ConstraintsJson(job, h);
}

nlohmann::json ParametersJson(const tune::TuningJob& job, const tune::TuneResult& r) {
  nlohmann::json params = nlohmann::json::array();
  for (std::size_t i = 0; i < job.parameters.size(); ++i) {
    const tune::Parameter& p = job.parameters[i];
    params.push_back({{"path", p.path},
                      {"min", p.min},
                      {"max", p.max},
                      {"scale", p.scale == tune::Scale::kLog ? "log" : "linear"},
                      {"initial", p.initial},
                      {"best", r.best_training.values[i]}});
  }
  return params;
}

nlohmann::json HistoryJson(const tune::TuningJob& job, const tune::TuneResult& r) {
  nlohmann::json history = nlohmann::json::array();
  for (const tune::HistoryEntry& h : r.history) {
    nlohmann::json e = {{"evaluation", h.evaluation},
                        {"objective", JsonNumber(h.objective)},
                        {"wall_s", h.wall_s},
                        {"safety", JsonNumber(h.safety)},
                        {"performance", JsonNumber(h.performance)},
                        {"values", h.values},
                        {"runs", h.runs}};
    AddConstraints(job, h, e);
    history.push_back(e);
  }
  return history;
}

/// nsga2: the front, each member with its objectives and every requirement's margin.
nlohmann::json FrontJson(const tune::TuningJob& job, const tune::TuneResult& r) {
  if (r.front.empty()) return nullptr;
  nlohmann::json front = nlohmann::json::array();
  for (int e : r.front) {
    const tune::HistoryEntry& h = r.history[static_cast<std::size_t>(e - 1)];
    nlohmann::json m = {{"evaluation", e},
                        {"safety", JsonNumber(h.safety)},
                        {"performance", JsonNumber(h.performance)},
                        {"values", h.values},
                        {"chosen", e == r.best_evaluation}};
    AddConstraints(job, h, m);
    front.push_back(m);
  }
  return front;
}

nlohmann::json RunSetsJson(const std::vector<tune::RunSet>& sets, bool certified) {
  nlohmann::json run_sets = nlohmann::json::array();
  for (const tune::RunSet& x : sets) {
    run_sets.push_back({{"name", x.name},
                        {"seed", x.seed},
                        {"first", x.first},
                        {"count", x.count},
                        {"flown", x.name != "certification" || certified}});
  }
  return run_sets;
}

double EvaluationsPerMinute(const tune::TuneResult& r) {
  return r.wall_s > 0 ? 60.0 * r.evaluations / r.wall_s : 0.0;
}

/// tuning.json: the job, its run sets, the search and its result, the selection, the
/// certification and every evaluation.
nlohmann::json TuningJson(const tune::TuningJob& job, const std::vector<tune::RunSet>& sets,
                          const tune::TuneResult& r,
                          const std::optional<tune::Certification>& cert) {
  nlohmann::json certification = nullptr;
  if (cert) {
    certification = {{"campaign", "certification-campaign.yaml"},
                     {"store", "certification.db"},
                     {"runs", cert->stats.runs},
                     {"pass", cert->pass},
                     {"stats", StatsJson(cert->stats)},
                     {"requirements", GateJson(cert->gate)}};
  }
  nlohmann::json constraints = nullptr;
  if (!job.constraints.requirements.empty()) {
    constraints = {{"requirements", job.constraints.source},
                   {"stages", job.constraints.stages},
                   {"feasible_found", r.feasible_found}};
  }
  return {
      {"job", job.name},
      {"job_file", job.file},
      {"campaign", job.campaign.name},
      {"campaign_file", job.campaign.file},
      {"campaign_hash", job.campaign.hash},
      {"training_runs", {{"first", 0}, {"count", job.training_runs}}},
      {"validation_runs", {{"first", tune::ValidationFirst(job)}, {"count", job.validation_runs}}},
      {"run_sets", RunSetsJson(sets, cert.has_value())},
      {"run_sets_disjoint", true},  // checked by Tune: no (seed, run id) in two sets
      {"constraints", constraints},
      {"method", r.method},
      {"converged", r.converged},
      {"stop_reason", r.stop_reason},
      {"evaluations", r.evaluations},
      {"resumed_evaluations", r.resumed_evaluations},
      {"best_evaluation", r.best_evaluation},
      {"runs_executed", r.runs_executed},
      {"wall_s", r.wall_s},
      {"evaluations_per_minute", EvaluationsPerMinute(r)},
      {"parameters", ParametersJson(job, r)},
      {"initial",
       {{"training", AssessmentJson(r.initial_training)},
        {"validation", AssessmentJson(r.initial_validation)}}},
      {"best",
       {{"training", AssessmentJson(r.best_training)},
        {"validation", AssessmentJson(r.best_validation)}}},
      {"choice", r.choice},
      {"selection", SelectionJson(r)},
      {"front", FrontJson(job, r)},
      {"certification", certification},
      {"history", HistoryJson(job, r)}};
}

/// history.csv, tuned.yaml and tuned-campaign.yaml: every evaluation's values, and the best
/// values as scenario keys and as a campaign.
void WriteTunedFiles(const std::filesystem::path& dir, const tune::TuningJob& job,
                     const tune::TuneResult& r) {
  std::ostringstream csv;
  csv << std::setprecision(17) << "evaluation,wall_s,objective";
  for (const tune::Parameter& p : job.parameters) csv << ',' << p.path;
  csv << '\n';
  for (const tune::HistoryEntry& h : r.history) {
    csv << h.evaluation << ',' << h.wall_s << ',' << h.objective;
    for (double v : h.values) csv << ',' << v;
    csv << '\n';
  }
  WriteFile(dir / "history.csv", csv.str());

  std::ostringstream yaml;
  yaml << std::setprecision(17) << "# Tuned by `wingman tune " << job.file << "`: " << r.method
       << ", " << r.evaluations << " evaluations, " << r.stop_reason << ".\n"
       << "# Scenario keys and values; write them into the scenario (or a campaign's base\n"
       << "# scenario) to fly the tuned gains.\n";
  for (std::size_t i = 0; i < job.parameters.size(); ++i) {
    yaml << job.parameters[i].path << ": " << r.best_training.values[i] << '\n';
  }
  WriteFile(dir / "tuned.yaml", yaml.str());
  WriteFile(dir / "tuned-campaign.yaml", tune::TunedCampaignYaml(job, r.best_training.values));
}

void PrintSelection(const tune::TuningJob& job, const tune::TuneResult& r) {
  for (const tune::SelectionEntry& e : r.selection) {
    std::cout << "  selection: evaluation " << e.evaluation << " (training objective "
              << e.objective << ") on " << job.selection.runs << " fresh runs (seed "
              << job.selection.seed << "): " << (e.pass ? "PASS" : "FAIL")
              << (e.evaluation == r.best_evaluation ? ", chosen" : "") << "\n";
    for (const mc::GateResult& g : e.gate) {
      if (!g.pass) std::cout << "    selection: " << g.text << "\n";
    }
  }
}

/// Each parameter's initial and best value, and the objective and requirements met on the
/// training and validation runs, initial against best.
void PrintComparison(const tune::TuningJob& job, const tune::TuneResult& r) {
  std::size_t width = 9;
  for (const tune::Parameter& p : job.parameters) width = std::max(width, p.path.size());
  std::cout << "  " << std::left << std::setw(static_cast<int>(width)) << "parameter" << std::right
            << "      initial          best\n";
  for (std::size_t i = 0; i < job.parameters.size(); ++i) {
    std::cout << "  " << std::left << std::setw(static_cast<int>(width)) << job.parameters[i].path
              << std::right << std::setw(11) << job.parameters[i].initial << "  " << std::setw(12)
              << r.best_training.values[i] << "\n";
  }
  std::cout << "  objective       initial      best    requirements met (initial -> best)\n"
            << "  training    " << std::setw(9) << r.initial_training.objective << " "
            << std::setw(9) << r.best_training.objective << "    " << Gate(r.initial_training)
            << " -> " << Gate(r.best_training) << "\n";
  std::cout << "  runs not ok: training " << NotOk(r.initial_training) << " -> "
            << NotOk(r.best_training) << "\n";
  if (job.validation_runs > 0) {
    std::cout << "  runs not ok: validation " << NotOk(r.initial_validation) << " -> "
              << NotOk(r.best_validation) << "\n";
    std::cout << "  validation  " << std::setw(9) << r.initial_validation.objective << " "
              << std::setw(9) << r.best_validation.objective << "    " << Gate(r.initial_validation)
              << " -> " << Gate(r.best_validation) << "\n";
    for (const mc::GateResult& g : r.best_validation.gate) {
      std::cout << "    validation, best: " << g.text << "\n";
    }
  }
}

void PrintSummary(const std::filesystem::path& dir, const tune::TuningJob& job,
                  const tune::TuneResult& r, const std::optional<tune::Certification>& cert) {
  std::cout << std::setprecision(5) << "tuned " << job.name << " with " << r.method << ": "
            << r.evaluations << " evaluations (" << r.runs_executed << " runs) in " << r.wall_s
            << " s, " << EvaluationsPerMinute(r) << " evaluations/min; " << r.stop_reason << "\n";
  PrintComparison(job, r);
  if (!job.constraints.requirements.empty()) {
    std::cout << "  constraints (the campaign's requirements, raced on up to "
              << job.constraints.stages.back() << " training runs): "
              << (r.feasible_found
                      ? "evaluation " + std::to_string(r.best_evaluation) + " met them all"
                      : std::string("no candidate met them all; the best is the "
                                    "least violation"))
              << "\n";
  }
  if (cert) {
    std::cout << "  certification on " << cert->stats.runs << " fresh runs (seed "
              << job.certification.seed << "): " << (cert->pass ? "PASS" : "FAIL") << "\n";
    for (const mc::GateResult& g : cert->gate) std::cout << "    certification: " << g.text << "\n";
  }
  std::cout << "  wrote " << (dir / "tuning.json").string()
            << ", history.csv, tuned.yaml, tuned-campaign.yaml"
            << (cert ? ", certification-campaign.yaml, certification.db" : "") << "\n";
}

int Tune(const TuneArgs& a) {
  tune::TuningJob job = tune::LoadTuningJob(a.job);
  if (a.max_evaluations > 0) job.optimizer.max_evaluations = a.max_evaluations;
  if (a.max_runs > 0) job.optimizer.max_runs = a.max_runs;
  const std::filesystem::path dir(a.out);
  std::filesystem::create_directories(dir);
  // One tuner per directory: a second would interleave the journal (or, with --fresh, delete
  // the first one's journal and certification store).
  const mc::WriterLock journal_lock((dir / "journal.tsv").string());
  const std::vector<tune::RunSet> sets = tune::RunSets(job);
  if (!tune::Disjoint(sets)) {  // LoadTuningJob's checks make this impossible
    throw std::logic_error("training, validation and certification runs overlap");
  }
  if (a.fresh) RemoveEarlierTuning(dir);

  tune::TuneOptions opt;
  opt.threads = a.threads;
  opt.journal_path = (dir / "journal.tsv").string();
  opt.selection_dir = dir.string();
  if (!a.quiet) {
    opt.note = [](const std::string& line) { std::cerr << line << "\n"; };
    opt.progress = ProgressLine(job);
  }
  std::cerr << "tuning " << job.name << ": " << job.parameters.size() << " parameters, "
            << job.training_runs << " training runs and " << job.validation_runs
            << " validation runs of " << job.campaign.name << ", "
            << MethodName(job.optimizer.method) << "\n";
  const tune::TuneResult r = tune::Tune(job, opt);
  if (r.resumed_evaluations > 0) {
    std::cerr << "resumed: " << r.resumed_evaluations << " evaluations read from "
              << opt.journal_path << "\n";
  }
  std::optional<tune::Certification> cert;
  if (job.certification.runs > 0 && !a.no_certify) {
    std::cerr << "certifying on " << job.certification.runs << " fresh runs (seed "
              << job.certification.seed << ") into " << (dir / "certification.db").string() << "\n";
    cert = tune::Certify(job, r.best_training.values, dir.string(), a.threads);
  }
  PrintSelection(job, r);
  WriteFile(dir / "tuning.json", TuningJson(job, sets, r, cert).dump(1) + "\n");
  WriteTunedFiles(dir, job, r);
  PrintSummary(dir, job, r, cert);
  return a.gate && cert && !cert->pass ? 1 : 0;
}

}  // namespace

int RunTune(const TuneArgs& a) {
  try {
    return Tune(a);
  } catch (const mc::StoreWriteError& e) {  // the journal or the certification store
    return ReportStoreFault("wingman tune", e);
  }
}

}  // namespace wingman::cli
