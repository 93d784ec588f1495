#include "mc_commands.h"

#include "json_out.h"
#include "json_stats.h"
#include "record_json.h"

#include <sys/stat.h>
#include <sys/statvfs.h>

#include <atomic>
#include <cerrno>
#include <cmath>
#include <csignal>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <nlohmann/json.hpp>
#include <optional>
#include <set>
#include <sstream>
#include <variant>

#include "store_fault.h"
#include "wingman/config.h"
#include "wingman/mc/runner.h"
#ifdef WINGMAN_HAVE_MPI
#include "wingman/mc/mpi_runner.h"
#endif
#include "wingman/mc/stats.h"

namespace wingman::cli {
namespace {

// The one piece of process-wide state: set by SIGINT/SIGTERM, read by the runner.
std::atomic<bool> g_stop{false};
extern "C" void OnSignal(int) { g_stop = true; }

constexpr int kBadInput = 2;

/// The why-section's circumstances and phases against their exposure (mc::ClassExposure).
void PrintExposure(std::ostream& o, const mc::CampaignStats& s) {
  if (s.exposure.empty()) return;
  o << "  why, against exposure: each circumstance's share of the class's events beside its share "
       "of the class's exposure (the flight time during which it held), and the rate ratio "
       "(events per exposure with it over without it; exact 95% interval); << driver: its "
       "interval above 1, >> below 1; background: held for 99 % of the exposure or more, "
       "never a driver\n";
  auto number = [](double x) {
    if (std::isnan(x)) return std::string("-");
    if (std::isinf(x)) return std::string("inf");
    std::ostringstream t;
    t << std::setprecision(3) << x;
    return t.str();
  };
  auto percent = [&](double share) { return number(100.0 * share) + " %"; };
  for (const mc::ClassExposure& x : s.exposure) {
    const std::string unit = x.unit == "pair_s"       ? "pair-s"
                             : x.unit == "follower_s" ? "follower-s"
                                                      : "aircraft-s";
    o << "    " << x.name << ": " << x.events << " events in " << number(x.exposure_s) << " "
      << unit << "\n";
    o << "      " << std::left << std::setw(18) << "" << std::right << std::setw(16) << "events"
      << std::setw(11) << "exposure"
      << "  rate ratio [95% CI]\n";
    for (const mc::ExposureStat& e : x.rows) {
      if (e.events == 0 && !(e.exposure_s > 0)) continue;  // never held, never had
      std::ostringstream ev;
      ev << e.events << " = " << percent(e.event_share);
      o << "      " << std::left << std::setw(18) << e.circumstance << std::right << std::setw(16)
        << ev.str() << std::setw(11) << percent(e.exposure_share) << "  " << number(e.ratio.value);
      if (!std::isnan(e.ratio.value)) {
        o << " [" << number(e.ratio.lower95) << ", " << number(e.ratio.upper95) << "]";
      }
      if (e.Background()) o << "  background";
      if (e.Driver()) o << "  << driver";
      if (e.Below()) o << "  >> below";
      o << "\n";
    }
  }
}

void PrintStats(std::ostream& o, const std::string& name, const mc::CampaignStats& s) {
  o << "campaign " << name << ": " << s.runs << " runs (";
  bool first = true;
  for (const auto& [k, v] : s.statuses) {
    o << (first ? "" : ", ") << v << " " << k;
    first = false;
  }
  o << ")\n";
  o << std::setprecision(4);
  o << "  metric (runs ok)               n      mean [95% CI]             p1 [95% CI]             "
       "p50       p95 [95% CI]            p99       min       max\n";
  // A censored metric's "never" (+inf): a run that did not do what the metric times.
  auto v = [](double x) {
    if (std::isinf(x) && x > 0) return std::string("never");
    std::ostringstream t;
    t << std::setprecision(4) << x;
    return t.str();
  };
  for (const mc::MetricStat& m : s.metrics) {
    if (m.n == 0) continue;
    auto q = [&](int i) { return m.quantiles[static_cast<std::size_t>(i)]; };
    const bool finite = m.n > m.never;
    o << "  " << std::left << std::setw(27) << m.name << std::right << std::setw(7) << m.n << "  "
      << std::setw(9) << (finite ? v(m.mean) : "-") << " ["
      << (finite ? v(m.mean_lower95) + ", " + v(m.mean_upper95) : "-") << "]  " << std::setw(9)
      << v(q(0).value) << " [" << v(q(0).lower95) << ", " << v(q(0).upper95) << "]  "
      << std::setw(9) << v(q(2).value) << "  " << std::setw(9) << v(q(4).value) << " ["
      << v(q(4).lower95) << ", " << v(q(4).upper95) << "]  " << std::setw(9) << v(q(5).value) << " "
      << std::setw(9) << v(m.min) << " " << std::setw(9) << v(m.max) << "\n";
    if (m.never > 0) {
      const std::size_t bracket = m.name.find('[');
      const std::string what =
          bracket == std::string::npos
              ? "every shape they were ordered"
              : m.name.substr(bracket + 1, m.name.size() - bracket - 2) + " once ordered";
      o << "  " << std::setw(36) << "" << m.never << " of the " << m.n << " never reached " << what
        << " (" << v(100.0 * m.never / m.n)
        << " %): never, beyond every bound, in the quantiles; the mean of the others\n";
    }
  }
  auto line = [&](const std::string& label, const mc::EventStat& e) {
    o << "    " << std::left << std::setw(44) << label << std::right << std::setw(6) << e.events
      << "/" << e.n << " = " << std::setw(9) << e.probability << "  [" << e.lower95 << ", "
      << e.upper95 << "]";
    if (e.count != e.events) o << "  (" << e.count << " events)";
    o << "\n";
  };
  o << "  events: runs with at least one (exact 95% Clopper-Pearson); the leader's own apart\n";
  for (const mc::EventStat& e : s.events) line("P(" + e.Label() + ")", e);
  if (!s.breakdown.empty())
    o << "  why: each event class by aircraft or pair, phase and circumstance\n";
  std::string last;
  for (const mc::EventBreakdown& b : s.breakdown) {
    if (b.name != last) o << "    " << b.name << "\n";
    last = b.name;
    for (const mc::EventStat& e : b.rows) {
      if (b.by == "while" && e.events == 0) continue;  // circumstances that never held
      // "who=followers while=link_stale" along `while` reads "link_stale (followers)".
      std::string label = e.selector;
      const std::string own = "who=followers ";
      const bool followers = label.rfind(own, 0) == 0;
      if (followers) label = label.substr(own.size());
      label = label.substr(label.find('=') + 1) + (followers ? " (followers)" : "");
      line("  by " + b.by + ": " + label, e);
    }
  }
  PrintExposure(o, s);
}

std::string Quote(const std::string& s) { return "'" + s + "'"; }

/// --shard K/N into `o`; false (said why) when it is not one.
bool ParseShard(const std::string& shard, mc::RunnerOptions& o) {
  const auto slash = shard.find('/');
  try {
    o.shard_k = std::stoi(shard.substr(0, slash));
    o.shard_n = std::stoi(shard.substr(slash + 1));
  } catch (...) {
    o.shard_k = 0;
  }
  if (slash == std::string::npos || o.shard_k < 1 || o.shard_n < 1 || o.shard_k > o.shard_n) {
    std::cerr << "wingman mc: --shard: expected K/N with 1 <= K <= N, got " << shard << "\n";
    return false;
  }
  return true;
}

#ifdef WINGMAN_HAVE_MPI
/// --mpi: the campaign flown by the ranks of `session` (rank 0 writes the store). False on a
/// worker rank, which says nothing: rank 0 reports.
bool FlyMpi(const mc::CampaignSpec& c, mc::RunnerOptions o, mc::MpiSession& session,
            mc::RunnerSummary* r) {
  // Workers hold nothing to save: a signal ends them at once. Rank 0 keeps the handler and
  // stops cleanly, committing what it has. When a rank dies, Open MPI 4.1 ends the job by
  // sending every other rank SIGCONT, then SIGTERM a second later
  // (odls_base_sigkill_timeout), then SIGKILL after another wait that the first rank dying
  // of its SIGTERM cuts to milliseconds: rank 0 therefore takes the SIGCONT as the stop.
  // (Ranks see no job-control SIGCONT: mpirun does not forward Ctrl-Z unless
  // orte_forward_job_control is set; then a resumed job stops here, resumably.)
  if (session.rank() != 0) {
    std::signal(SIGINT, SIG_DFL);
    std::signal(SIGTERM, SIG_DFL);
  } else {
    std::signal(SIGCONT, OnSignal);
  }
  o.progress = false;
  *r = mc::RunCampaignMpi(c, o);
  if (session.rank() != 0) return false;
  if (r->interrupted) session.Abandon();
  return true;
}
#endif

void PrintRunSummary(const mc::CampaignSpec& c, const McArgs& a, const mc::RunnerSummary& r) {
  std::cout << "campaign " << c.name << ": " << r.planned << " runs in shard " << a.shard << ", "
            << r.skipped << " already stored, " << r.executed << " run now (" << r.failures
            << " not ok";
  if (r.crashed_found) std::cout << ", " << r.crashed_found << " crashed a previous process";
  std::cout << ") in " << std::fixed << std::setprecision(1) << r.wall_s << " s";
  if (r.executed > 0 && r.wall_s > 0) std::cout << " (" << r.executed / r.wall_s << " runs/s)";
  std::cout << "\nstore           " << a.out << "\n" << std::defaultfloat;
}

/// A campaign stopped before its end: what is stored and how to resume. Exit status 3.
int ReportInterrupted(const McArgs& a, const mc::RunnerSummary& r) {
  if (a.mpi) {
    // A rank died (Open MPI then ends the job: SIGCONT, SIGTERM, SIGKILL to every rank) or
    // mpirun was interrupted; what was received is committed, the runs in flight are not.
    std::cerr << "wingman mc --mpi: the MPI job was stopped before the campaign finished (a "
                 "rank died, or mpirun was interrupted or killed). "
              << r.skipped + r.executed << " of " << r.planned
              << " runs are stored, each whole; the store is consistent.";
    if (!r.abandoned.empty()) {
      std::cerr << " In flight and not stored (run again on resume): run";
      if (r.abandoned.size() > 1) std::cerr << "s";
      for (std::size_t i = 0; i < r.abandoned.size(); ++i) {
        std::cerr << (i ? ", " : " ") << r.abandoned[i];
      }
      std::cerr << ".";
    }
    std::cerr << " Resume with the same command, or without MPI:\n  wingman mc "
              << Quote(a.campaign) << " --out " << Quote(a.out);
  } else {
    std::cerr << "wingman mc: interrupted; finished runs are stored. Resume with:\n"
              << "  wingman mc " << Quote(a.campaign) << " --out " << Quote(a.out);
  }
  if (a.threads) std::cerr << " --threads " << a.threads;
  if (a.shard != "1/1") std::cerr << " --shard " << a.shard;
  std::cerr << std::endl;
  return 3;
}

/// --gate: the campaign's requirements on the store, and --junit; exit status 1 on a failure.
int GateStore(const mc::CampaignSpec& c, const McArgs& a) {
  const mc::Store store = mc::Store::Open(a.out, true);
  const mc::CampaignStats s = mc::ComputeStats(store.ReadAll(), c.requirements);
  const auto results = mc::EvaluateRequirements(s, c.requirements);
  bool ok = true;
  std::cout << "gate (" << results.size() << " requirements)\n";
  for (const mc::GateResult& g : results) {
    // A requirement with an estimate option is estimate's (docs/ANALYSIS.md): shown, not gated.
    if (g.requirement.estimate) {
      std::cout << "  " << g.text << " [not gated here: checked by `wingman estimate "
                << Quote(a.campaign) << " --gate`]\n";
      continue;
    }
    std::cout << "  " << g.text << "\n";
    ok = ok && g.pass;
  }
  if (!a.junit.empty()) {
    std::ofstream junit(a.junit);
    std::vector<mc::GateResult> gated;
    for (const mc::GateResult& g : results) {
      if (!g.requirement.estimate) gated.push_back(g);
    }
    junit << mc::JUnitXml(c.name, gated);
    junit.close();
    if (!junit) throw mc::OutputFault(a.junit, errno);
    std::cout << "junit           " << a.junit << "\n";
  }
  std::cout << (ok ? "gate: pass\n" : "gate: FAIL\n");
  return ok ? 0 : 1;
}

int RunMc() {
  McArgs& a = McArguments();
  const mc::CampaignSpec c = mc::LoadCampaign(a.campaign);
  mc::RunnerOptions o;
  o.out_path = a.out;
  o.threads = a.threads;
  o.rerun_failed = a.rerun_failed;
  o.progress = !a.quiet;
  o.stop = &g_stop;
  if (!ParseShard(a.shard, o)) return kBadInput;
  std::signal(SIGINT, OnSignal);
  std::signal(SIGTERM, OnSignal);
  mc::RunnerSummary r;
#ifdef WINGMAN_HAVE_MPI
  std::optional<mc::MpiSession> session;  // until the end: its destructor ends MPI
  if (a.mpi && !FlyMpi(c, o, session.emplace(), &r)) return 0;
#else
  if (a.mpi) {
    std::cerr << "wingman mc: --mpi: this wingman was built without MPI\n";
    return kBadInput;
  }
#endif
  if (!a.mpi) r = mc::RunCampaign(c, o);
  PrintRunSummary(c, a, r);
  if (r.interrupted) return ReportInterrupted(a, r);
  return a.gate ? GateStore(c, a) : 0;
}

int RunStats() {
  const mc::Store store = mc::Store::Open(McArguments().store, true);
  const auto meta = store.Meta();
  std::vector<mc::Requirement> requirements;
  try {
    const mc::CampaignSpec c =
        mc::ParseCampaign(meta.at("campaign_text"), meta.at("campaign_file"),
                          meta.at("scenario_file"), meta.at("scenario_text"));
    requirements = c.requirements;
  } catch (const std::exception&) {
  }
  const mc::CampaignStats s = mc::ComputeStats(store.ReadAll(), requirements);
  if (McArguments().json) {
    nlohmann::json j = StatsJson(s);
    j["requirements"] = GateJson(mc::EvaluateRequirements(s, requirements));
    j["campaign"] = meta.at("campaign_name");
    j["config_hash"] = meta.at("config_hash");
    std::cout << j.dump(2, ' ', false, nlohmann::json::error_handler_t::replace) << "\n";
  } else {
    PrintStats(std::cout, meta.at("campaign_name"), s);
  }
  return 0;
}

// The export's renderings, from the record schema (record.h): a number as the store holds it
// (nothing for NaN), a text as it is (CSV quoting where needed), a flag as 0 or 1.
std::string CsvText(const std::string& v) {
  if (v.find_first_of(",\"\n") == std::string::npos) return v;
  std::string o = "\"";
  for (char ch : v) o += ch == '"' ? std::string("\"\"") : std::string(1, ch);
  return o + "\"";
}
void CsvField(std::ostream& o, const std::string& v, bool) { o << CsvText(v); }
void CsvField(std::ostream& o, int v, bool nullable) {
  if (!nullable || v >= 0) o << v;
}
void CsvField(std::ostream& o, double v, bool) {
  if (std::isfinite(v)) o << v;
}
void CsvField(std::ostream& o, bool v, bool) { o << (v ? 1 : 0); }

/// `wingman export --csv --table NAME` of a child table: run_id, seq and the schema's columns.
template <typename Row>
void WriteTableCsv(std::ostream& out, const mc::Store& store, const mc::Table<Row>& t) {
  out << "run_id,seq";
  for (const mc::Column<Row>& c : t.columns) out << ',' << c.name;
  out << '\n';
  store.ForEach([&](const mc::RunRecord& r) {
    const std::vector<Row>& rows = r.*t.rows;
    for (std::size_t i = 0; i < rows.size(); ++i) {
      out << r.run_id << ',' << i;
      for (const mc::Column<Row>& c : t.columns) {
        out << ',';
        std::visit([&](auto member) { CsvField(out, rows[i].*member, c.nullable); }, c.member);
      }
      out << '\n';
    }
  });
}

void WriteRunsCsv(std::ostream& out, const mc::Store& store) {
  out << "run_id,status,wall_s";
  for (const char* c : mc::kMetricColumns) out << ',' << c;
  out << ",message,dispersed\n";
  auto quoted = [](const std::string& v) {  // always quoted: a message or a JSON object
    std::string o = "\"";
    for (char ch : v) o += ch == '"' ? std::string("\"\"") : std::string(1, ch);
    return o + "\"";
  };
  store.ForEach([&](const mc::RunRecord& r) {
    out << r.run_id << ',' << r.status << ',' << r.wall_s;
    for (double v : r.metrics) CsvField(out << ',', v, true);
    out << ',' << quoted(r.message) << ',' << quoted(r.dispersed_json) << '\n';
  });
}

/// One run of `wingman export --json`: its columns, metrics, drawn values and child tables.
nlohmann::json RunJson(const mc::RunRecord& r) {
  nlohmann::json m = nlohmann::json::object();
  for (std::size_t i = 0; i < r.metrics.size(); ++i)
    m[mc::kMetricColumns[i]] = JsonNumber(r.metrics[i]);
  nlohmann::json run = {{"run_id", r.run_id},
                        {"status", r.status},
                        {"message", r.message},
                        {"wall_s", r.wall_s},
                        {"metrics", m},
                        {"dispersed", nlohmann::json::parse(r.dispersed_json, nullptr, false)}};
  mc::ForEachTable([&](const auto& t) {
    nlohmann::json rows = nlohmann::json::array();
    for (const auto& row : r.*t.rows) rows.push_back(RowJson(row, t.columns));
    run[t.name] = std::move(rows);
  });
  return run;
}

/// A column's type in the schema's words.
template <typename Row, typename T>
constexpr const char* ColumnType(T Row::*) {
  if constexpr (std::is_same_v<T, std::string>) return "text";
  if constexpr (std::is_same_v<T, int>) return "integer";
  if constexpr (std::is_same_v<T, double>) return "real";
  return "flag";
}

/// `wingman export --schema`: what a store holds and what the statistics call things, from the
/// declarations every part iterates (record.h, campaign.h, stats.h), for readers such as the
/// report.
nlohmann::json SchemaJson() {
  nlohmann::json tables = nlohmann::json::object();
  mc::ForEachTable([&](const auto& t) {
    nlohmann::json cols = nlohmann::json::array();
    for (const auto& c : t.columns) {
      const char* type = std::visit([](auto m) { return ColumnType(m); }, c.member);
      cols.push_back({{"name", c.name}, {"type", type}, {"nullable", c.nullable}});
    }
    tables[t.name] = cols;
  });
  nlohmann::json classes = nlohmann::json::array();
  for (const mc::EventClass& c : mc::kEventClasses) {
    classes.push_back({{"metric", c.metric},
                       {"kind", c.kind},
                       {"pair", c.pair},
                       {"default_who", c.default_who},
                       {"of_ordering_runs", c.of_ordering_runs}});
  }
  nlohmann::json circumstances = nlohmann::json::array();
  for (const mc::Circumstance& c : mc::kCircumstances) {
    circumstances.push_back({{"name", c.name},
                             {"negation", c.negation ? nlohmann::json(c.negation) : nullptr},
                             {"about", c.about}});
  }
  return {{"store_schema_version", mc::kStoreSchemaVersion},
          {"metric_columns", mc::kMetricColumns},
          {"censored_metrics", mc::kCensoredMetrics},
          {"run_shares", mc::kRunShares},
          {"tables", tables},
          {"event_classes", classes},
          {"circumstances", circumstances}};
}

int RunExport() {
  McArgs& a = McArguments();
  if (a.schema) {
    std::cout << SchemaJson().dump(1) << "\n";
    return 0;
  }
  if (a.store.empty()) {
    std::cerr << "wingman export: give a store (or --schema)\n";
    return kBadInput;
  }
  if (a.csv == a.as_json) {
    std::cerr << "wingman export: give exactly one of --csv and --json\n";
    return kBadInput;
  }
  std::ofstream file;
  std::ostream* out = &std::cout;
  if (!a.out_file.empty()) {
    struct stat st;
    if (::stat(a.out_file.c_str(), &st) == 0) {
      std::cerr << "wingman export: " << a.out_file << " exists; not overwritten\n";
      return kBadInput;
    }
    file.open(a.out_file);
    if (!file) throw mc::OutputFault(a.out_file, errno);
    out = &file;
  }
  const mc::Store store = mc::Store::Open(a.store, true);
  *out << std::setprecision(17);
  if (a.csv && a.table == "runs") {
    WriteRunsCsv(*out, store);
  } else if (a.csv) {
    mc::ForEachTable([&](const auto& t) {
      if (a.table == t.name) WriteTableCsv(*out, store, t);
    });
  } else {
    nlohmann::json rows = nlohmann::json::array();
    store.ForEach([&](const mc::RunRecord& r) { rows.push_back(RunJson(r)); });
    nlohmann::json meta = store.Meta();
    *out << nlohmann::json{{"meta", meta}, {"runs", rows}}.dump(
                1, ' ', false, nlohmann::json::error_handler_t::replace)
         << "\n";
  }
  if (file.is_open()) {
    file.close();
    if (!file) {  // a full disk: no cut export is left behind
      // The write that failed is past (errno is another call's by now): the file system says.
      struct statvfs fs;
      const std::string dir = std::filesystem::absolute(a.out_file).parent_path().string();
      const int err = ::statvfs(dir.c_str(), &fs) == 0 && fs.f_bavail == 0 ? ENOSPC : EIO;
      std::filesystem::remove(a.out_file);
      const mc::StoreWriteError e = mc::OutputFault(a.out_file, err);
      throw mc::StoreWriteError(e.cause(), std::string(e.what()) + "; the cut file was removed");
    }
  }
  return 0;
}

int RunReplay() {
  McArgs& a = McArguments();
  const mc::Store store = mc::Store::Open(a.store, true);
  const auto meta = store.Meta();
  mc::RunRecord stored;
  if (!store.Read(a.run, &stored)) {
    std::cerr << "wingman replay: " << a.store << " has no run " << a.run << "\n";
    return kBadInput;
  }
  const mc::CampaignSpec c = mc::ParseCampaign(meta.at("campaign_text"), meta.at("campaign_file"),
                                               meta.at("scenario_file"), meta.at("scenario_text"));
  // A run of falsify, estimate or sensitivity was sampled at its point of the unit cube.
  const std::vector<double> unit = mc::UnitOf(stored.dispersed_json);
  const mc::RunRecord again = mc::ExecuteRun(c, mc::MakeRunContext(c), a.run, a.trace, {}, unit);
  std::string diff;
  const bool same = mc::SameBits(stored, again, &diff);
  std::cout << "run " << a.run << " of " << meta.at("campaign_name") << ": " << again.status
            << (again.message.empty() ? "" : " (" + again.message + ")") << "\n";
  if (!a.trace.empty()) std::cout << "trace           " << a.trace << "\n";
  if (same) {
    std::cout << "replay matches the stored row bit for bit\n";
    return 0;
  }
  std::cout << "replay DIFFERS from the stored row: " << diff << "\n";
  return 1;
}

int RunVerify() {
  McArgs& a = McArguments();
  const mc::Store store = mc::Store::Open(a.store, true);  // quick_check, schema, meta checksum
  const long rows = store.Verify();                        // every row's checksum
  std::cout << a.store << ": " << rows << " rows, every checksum matches\n";
  if (a.fraction <= 0 || rows == 0) return 0;
  const auto meta = store.Meta();
  const mc::CampaignSpec c = mc::ParseCampaign(meta.at("campaign_text"), meta.at("campaign_file"),
                                               meta.at("scenario_file"), meta.at("scenario_text"));
  const mc::RunContext ctx = mc::MakeRunContext(c);
  // An even sample of the stored rows in run-id order: the same ones on every call.
  std::vector<long> ids;
  store.ForEachStatus([&](long run, const std::string&) { ids.push_back(run); });
  const long want = std::min<long>(rows, std::lround(std::ceil(a.fraction * rows)));
  long differ = 0;
  for (long k = 0; k < want; ++k) {
    const long run = ids[static_cast<std::size_t>(k * rows / want)];
    mc::RunRecord stored;
    if (!store.Read(run, &stored)) continue;
    const mc::RunRecord again =
        mc::ExecuteRun(c, ctx, run, "", {}, mc::UnitOf(stored.dispersed_json));
    std::string diff;
    if (!mc::SameBits(stored, again, &diff)) {
      ++differ;
      std::cout << "run " << run << " differs: " << diff << "\n";
    }
  }
  std::cout << want << " runs replayed, " << differ << " differ\n";
  return differ ? 1 : 0;
}

int RunMerge() {
  McArgs& a = McArguments();
  if (a.inputs.empty()) {
    std::cerr << "wingman merge: no input stores\n";
    return kBadInput;
  }
  std::vector<mc::Store> in;
  for (const std::string& p : a.inputs) in.push_back(mc::Store::Open(p, true));
  const auto first = in.front().Meta();
  std::set<int> shards;
  int shard_n = 0;
  std::map<long, std::string> owner;
  for (std::size_t i = 0; i < in.size(); ++i) {
    const auto m = in[i].Meta();
    if (m.at("config_hash") != first.at("config_hash") || m.at("seed") != first.at("seed")) {
      std::cerr << "wingman merge: " << a.inputs[i] << " holds campaign " << m.at("campaign_name")
                << " (hash " << m.at("config_hash") << ", seed " << m.at("seed") << "), not "
                << first.at("campaign_name") << " (hash " << first.at("config_hash") << ", seed "
                << first.at("seed") << ")\n";
      return kBadInput;
    }
    const std::string sh = m.at("shard");
    const int k = std::stoi(sh.substr(0, sh.find('/'))), n = std::stoi(sh.substr(sh.find('/') + 1));
    if (shard_n && n != shard_n) {
      std::cerr << "wingman merge: shards of different splits (" << shard_n << " and " << n
                << ")\n";
      return kBadInput;
    }
    shard_n = n;
    shards.insert(k);
    for (const auto& [run, status] : in[i].Statuses()) {
      if (owner.count(run)) {
        std::cerr << "wingman merge: run " << run << " is in both " << owner[run] << " and "
                  << a.inputs[i] << "; refusing duplicates\n";
        return kBadInput;
      }
      owner[run] = a.inputs[i];
    }
  }
  auto meta = first;
  const bool complete = static_cast<int>(shards.size()) == shard_n;
  std::string list;
  for (int k : shards) list += (list.empty() ? "" : ",") + std::to_string(k);
  meta["shard"] = complete ? "1/1" : list + "/" + std::to_string(shard_n);
  meta["merged_from"] = std::to_string(in.size()) + " stores";
  mc::Store out = mc::Store::Create(a.out, meta);
  long rows = 0;
  try {
    for (const mc::Store& s : in) {
      const auto all = s.ReadAll();
      out.Write(all);
      rows += static_cast<long>(all.size());
    }
  } catch (const mc::StoreWriteError& e) {
    // A merge is not resumed (its output must not exist): say what to remove.
    throw mc::StoreWriteError(e.cause(), "merge stopped after " + std::to_string(rows) +
                                             " runs: " + e.what() + "; " + a.out +
                                             " holds part of the merge: delete it (with its "
                                             "-wal and -shm files) and merge again");
  }
  std::cout << "merged " << rows << " runs from " << in.size() << " stores into " << a.out
            << (complete ? "" : " (not every shard: the merged store cannot be resumed)") << "\n";
  return 0;
}

}  // namespace

int RunMcCommands(const McCommands& cmds) {
  try {
    if (*cmds.mc) return RunMc();
    if (*cmds.stats) return RunStats();
    if (*cmds.exporter) return RunExport();
    if (*cmds.replay) return RunReplay();
    if (*cmds.merge) return RunMerge();
    if (*cmds.verify) return RunVerify();
  } catch (const ConfigError& e) {
    std::cerr << e.what() << "\n";
    return kBadInput;
  } catch (const mc::StoreError& e) {
    return ReportStoreFault("wingman", e);
  }
  return -1;
}

}  // namespace wingman::cli
