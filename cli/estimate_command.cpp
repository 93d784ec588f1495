#include "estimate_command.h"

#include <cerrno>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "json_out.h"
#include "store_fault.h"
#include "wingman/analysis/estimate.h"
#include "wingman/config.h"
#include "wingman/mc/design.h"
#include "wingman/mc/store.h"

namespace wingman::cli {
namespace {

namespace fs = std::filesystem;
using analysis::EstimateOptions;
using analysis::EstimateResult;

std::string Num(double v, int digits = 4) {
  std::ostringstream s;
  s.precision(digits);
  s << v;
  return s.str();
}

/// Writes `text` to `p` whole or not at all (a temporary beside it, renamed).
void WriteFile(const fs::path& p, const std::string& text) {
  const fs::path tmp = p.string() + ".tmp";
  std::ofstream out(tmp, std::ios::trunc);
  out << text;
  out.close();
  if (!out) throw mc::OutputFault(tmp.string(), errno);
  std::error_code ec;
  fs::rename(tmp, p, ec);
  if (ec) throw mc::OutputFault(p.string(), ec.value());
}

nlohmann::json ResultJson(const mc::CampaignSpec& c, const mc::Requirement& q,
                          const EstimateOptions& o, const EstimateResult& r) {
  nlohmann::json levels = nlohmann::json::array();
  for (const analysis::EstimateLevel& l : r.levels) {
    levels.push_back({{"level", l.level},
                      {"threshold", JsonNumber(l.threshold)},
                      {"conditional_probability", JsonNumber(l.conditional)},
                      {"samples", l.samples},
                      {"runs", l.runs},
                      {"first_run", l.first_run},
                      {"acceptance", JsonNumber(l.acceptance)},
                      {"proposal_scale", JsonNumber(l.scale)},
                      {"gamma", JsonNumber(l.gamma)},
                      {"cov", JsonNumber(l.cov)}});
  }
  nlohmann::json options = {{"method", o.method}, {"runs", o.runs}, {"seed", o.seed}};
  if (o.method == "subset") {
    options["p0"] = o.p0;
    options["proposal_scale"] = o.proposal_scale;
    options["max_levels"] = o.max_levels;
  }
  return {{"command", "estimate"},
          {"campaign", c.name},
          {"campaign_file", c.file},
          {"config_hash", c.hash},
          {"event", r.event},
          {"requirement", q.origin},
          {"options", options},
          {"probability", JsonNumber(r.probability)},
          {"cov", JsonNumber(r.cov)},
          {"lower95", JsonNumber(r.lower95)},
          {"upper95", JsonNumber(r.upper95)},
          {"interval", o.method == "subset" ? "lognormal from the CoV" : "Clopper-Pearson"},
          {"runs", r.runs},
          {"failures", r.failures},
          {"reached", r.reached},
          {"levels", levels},
          {"store", "runs.db"}};
}

void PrintResult(const EstimateOptions& o, const EstimateResult& r, const fs::path& dir) {
  std::cout << "estimate        P(" << r.event << ") by "
            << (o.method == "subset" ? "subset simulation" : "crude sampling") << "\n";
  if (o.method == "subset") {
    std::cout << "  level  threshold     conditional  runs    acceptance  gamma   cov\n";
    for (const analysis::EstimateLevel& l : r.levels) {
      std::cout << "  " << std::left << std::setw(6) << l.level << " " << std::setw(13)
                << Num(l.threshold) << " " << std::setw(12) << Num(l.conditional) << " "
                << std::setw(7) << l.runs << " " << std::setw(11) << Num(l.acceptance, 3) << " "
                << std::setw(7) << Num(l.gamma, 3) << " " << Num(l.cov, 3) << std::right << "\n";
    }
  }
  std::cout << "P               " << Num(r.probability)
            << (r.reached ? "" : " (not reached within --max-levels; P is below upper95)") << "\n"
            << "cov             " << Num(r.cov, 3) << "\n"
            << "95 % interval   " << Num(r.lower95) << " .. " << Num(r.upper95) << " ("
            << (o.method == "subset" ? "lognormal from the CoV" : "Clopper-Pearson") << ")\n"
            << "runs            " << r.runs << " (" << r.flown << " flown, " << r.reused
            << " read back from the store)";
  if (o.method == "crude") std::cout << ", " << r.failures << " with margin <= 0";
  std::cout << "\nresult          " << (dir / "result.json").string() << "\n";
}

EstimateResult RunOne(const mc::CampaignSpec& c, const mc::Requirement& q, const EstimateOptions& o,
                      const fs::path& dir, bool print) {
  fs::create_directories(dir);
  EstimateOptions opt = o;
  opt.store = (dir / "runs.db").string();
  const EstimateResult r = analysis::Estimate(c, q, opt);
  WriteFile(dir / "result.json", ResultJson(c, q, opt, r).dump(2) + "\n");
  if (print) PrintResult(opt, r, dir);
  return r;
}

/// `--gate`: each requirement with an `estimate:` option, estimated into DIR/requirement-N.
int Gate(const EstimateArgs& a, const mc::CampaignSpec& c, const EstimateOptions& base) {
  const fs::path dir(a.out);
  nlohmann::json gate = nlohmann::json::array();
  bool ok = true;
  int checked = 0;
  std::vector<std::string> lines;
  for (std::size_t i = 0; i < c.requirements.size(); ++i) {
    const mc::Requirement& q = c.requirements[i];
    if (!q.estimate) continue;
    ++checked;
    EstimateOptions o = base;
    o.method = q.estimate->method;
    o.runs = q.estimate->runs;
    const fs::path sub = dir / ("requirement-" + std::to_string(i));
    const EstimateResult r = RunOne(c, q, o, sub, false);
    const double v = q.stat == "probability_upper95"   ? r.upper95
                     : q.stat == "probability_lower95" ? r.lower95
                                                       : r.probability;
    const bool pass = (!q.min || v >= *q.min) && (!q.max || v <= *q.max);
    ok = ok && pass;
    std::ostringstream t;
    t << "P(" << r.event << ") " << q.stat << " by " << o.method << " ("
      << (o.method == "subset"
              ? std::to_string(r.levels.size()) + (r.levels.size() == 1 ? " level, " : " levels, ")
              : "")
      << r.runs << " runs; P = " << Num(r.probability) << ", cov " << Num(r.cov, 3)
      << ") = " << Num(v);
    if (q.max) t << " <= " << Num(*q.max, 10);
    if (q.min) t << (q.max ? " and" : "") << " >= " << Num(*q.min, 10);
    t << ": " << (pass ? "pass" : "FAIL");
    lines.push_back(t.str());
    gate.push_back({{"requirement", q.origin},
                    {"index", i},
                    {"metric", q.metric},
                    {"stat", q.stat},
                    {"value", JsonNumber(v)},
                    {"pass", pass},
                    {"text", t.str()},
                    {"result", sub.filename().string() + "/result.json"}});
  }
  if (checked == 0) {
    throw ConfigError(c.file, 0, "requirements",
                      "--gate: no requirement carries an estimate option (e.g. estimate: "
                      "{method: subset, runs_per_level: 1000})");
  }
  WriteFile(dir / "result.json", nlohmann::json{{"command", "estimate --gate"},
                                                {"campaign", c.name},
                                                {"config_hash", c.hash},
                                                {"gate", gate},
                                                {"pass", ok}}
                                         .dump(2) +
                                     "\n");
  std::cout << "gate (" << checked << " requirements checked by estimate)\n";
  for (const std::string& l : lines) std::cout << "  " << l << "\n";
  std::cout << (ok ? "gate: pass\n" : "gate: FAIL\n");
  return ok ? 0 : 1;
}

}  // namespace

int RunEstimate(const EstimateArgs& a) {
  const mc::CampaignSpec c = mc::LoadCampaign(a.campaign);
  EstimateOptions o;
  o.method = a.method;
  o.runs = a.runs > 0 ? a.runs : a.method == "subset" ? 1000 : 10000;
  o.seed = a.seed >= 0 ? static_cast<std::uint64_t>(a.seed) : c.seed;
  o.max_levels = a.max_levels;
  o.threads = a.threads;
  o.progress = !a.quiet;
  try {
    if (a.gate) {
      if (!a.event.empty() || a.requirement >= 0) {
        throw std::invalid_argument(
            "--gate estimates the requirements that carry an estimate option; give no --event "
            "or --requirement with it");
      }
      return Gate(a, c, o);
    }
    if (a.event.empty() == (a.requirement < 0)) {
      throw std::invalid_argument("expected one of --event E or --requirement N");
    }
    mc::Requirement q;
    if (!a.event.empty()) {
      q = mc::EventRequirement(a.event);
    } else {
      if (c.requirements.empty()) {
        throw std::invalid_argument("--requirement: " + a.campaign + " has no requirements");
      }
      if (a.requirement >= static_cast<int>(c.requirements.size())) {
        throw std::invalid_argument(
            "--requirement: expected 0 to " + std::to_string(c.requirements.size() - 1) + " (" +
            a.campaign + " has " + std::to_string(c.requirements.size()) +
            " requirements, counted from 0), got " + std::to_string(a.requirement));
      }
      q = c.requirements[static_cast<std::size_t>(a.requirement)];
    }
    (void)RunOne(c, q, o, a.out, true);
    return 0;
  } catch (const std::invalid_argument& e) {
    std::cerr << "wingman estimate: " << e.what() << "\n";
    return 2;
  } catch (const mc::StoreError& e) {
    return ReportStoreFault("wingman estimate", e);
  } catch (const std::runtime_error& e) {
    std::cerr << "wingman estimate: " << e.what() << "\n";
    return 2;
  }
}

}  // namespace wingman::cli
