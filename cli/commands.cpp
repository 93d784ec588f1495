// The declarations of every subcommand's options, apart from running them: CLI11 only, so
// every wingman program (the front and its helpers, docs/ARCHITECTURE.md) parses the same
// command line and prints the same help.

#include "falsify_command.h"
#include "live.h"
#include "mc_commands.h"
#include "tune_command.h"
#include "wingman/mc/record.h"

namespace wingman::cli {
namespace {

/// What `export --table` takes: runs, then the schema's child tables (record.h).
std::vector<std::string> TableNames() {
  std::vector<std::string> names{"runs"};
  mc::ForEachTable([&](const auto& t) { names.emplace_back(t.name); });
  return names;
}

}  // namespace

McArgs& McArguments() {
  static McArgs a;
  return a;
}

McCommands AddMcCommands(CLI::App& app) {
  McArgs& a = McArguments();
  McCommands c;
  c.mc = app.add_subcommand("mc", "Run (or resume) a Monte-Carlo campaign into one SQLite store");
  c.mc->add_option("campaign", a.campaign, "Campaign YAML file")->required();
  c.mc->add_option("--out", a.out, "The campaign's store (SQLite)")->required();
  c.mc->add_option("--threads", a.threads, "Worker threads (default: all cores)")
      ->check(CLI::Range(1, 4096));
  c.mc->add_option("--shard", a.shard, "Run only shard K of N (K/N) into this store");
  c.mc->add_flag("--rerun-failed", a.rerun_failed,
                 "Re-run stored runs that errored, crashed or timed out");
  c.mc->add_flag("--gate", a.gate, "Evaluate the campaign's requirements; exit 1 when one fails");
  c.mc->add_option("--junit", a.junit, "With --gate: write JUnit XML here");
  c.mc->add_flag("--quiet", a.quiet, "No progress lines");
  c.mc->add_flag("--mpi", a.mpi,
                 "Under mpirun: rank 0 hands run ids to the other ranks and writes the store");
  c.stats = app.add_subcommand("stats", "Statistics of a campaign store with 95% intervals");
  c.stats->add_option("store", a.store, "Campaign store")->required();
  c.stats->add_flag("--json", a.json, "Print as one JSON object");
  c.exporter = app.add_subcommand("export", "Export a campaign store's rows");
  c.exporter->add_option("store", a.store, "Campaign store");
  c.exporter->add_flag("--schema", a.schema,
                       "Print the record schema (JSON): metric columns, tables and their "
                       "columns, event classes, circumstances");
  c.exporter->add_flag("--csv", a.csv, "As CSV");
  c.exporter->add_flag("--json", a.as_json, "As JSON");
  c.exporter->add_option("--out", a.out_file, "Write here instead of standard output");
  c.exporter
      ->add_option("--table", a.table, "CSV: which table (runs or a child table of the schema)")
      ->check(CLI::IsMember(TableNames()));
  c.replay = app.add_subcommand("replay", "Re-run one stored run and check it bit for bit");
  c.replay->add_option("store", a.store, "Campaign store")->required();
  c.replay->add_option("--run", a.run, "Run id")->required()->check(CLI::Range(0L, 1L << 40));
  c.replay->add_option("--trace", a.trace, "Write the run's trace (CSV)");
  c.verify = app.add_subcommand(
      "verify", "Check a store: SQLite's check, every row's checksum, a sample replayed");
  c.verify->add_option("store", a.store, "Campaign store")->required();
  c.verify->add_option("--replay", a.fraction, "Replay this fraction of the runs (0: none)")
      ->check(CLI::Range(0.0, 1.0));
  c.merge = app.add_subcommand("merge", "Merge shard stores of one campaign into a new store");
  c.merge->add_option("out", a.out, "New store (must not exist)")->required();
  c.merge->add_option("inputs", a.inputs, "Shard stores")->required();
  return c;
}

void AddTuneCommand(CLI::App& app, TuneArgs* a) {
  a->cmd = app.add_subcommand(
      "tune",
      "Tune gains against a campaign's requirements (NLopt, Ceres, pagmo), validated and "
      "certified on unseen runs");
  a->cmd->add_option("job", a->job, "Tuning job YAML (docs/TUNING.md)")->required();
  a->cmd
      ->add_option("--out", a->out,
                   "Directory for tuning.json, history.csv, tuned.yaml and tuned-campaign.yaml")
      ->required();
  a->cmd->add_option("--threads", a->threads, "OpenMP threads (default: all cores)")
      ->check(CLI::Range(1, 4096));
  a->cmd
      ->add_option("--max-evaluations", a->max_evaluations,
                   "Override the job's optimizer.max_evaluations")
      ->check(CLI::Range(1, 10000000));
  a->cmd
      ->add_option("--max-runs", a->max_runs,
                   "Override the job's optimizer.max_runs (simulated runs, racing included)")
      ->check(CLI::Range(1L, 1'000'000'000'000L));
  a->cmd->add_flag("--quiet", a->quiet, "No progress lines");
  a->cmd->add_flag("--fresh", a->fresh,
                   "Start afresh: discard DIR/journal.tsv and DIR/certification.db (default: "
                   "resume from them)");
  a->cmd->add_flag("--gate", a->gate,
                   "Exit 1 unless the tuned values pass every requirement on the certification "
                   "runs");
  a->cmd->add_flag("--no-certify", a->no_certify, "Skip the job's certification runs");
}

void AddLiveCommand(CLI::App& app, LiveArgs* a) {
  a->cmd = app.add_subcommand(
      "live", "Fly a scenario at the wall clock's pace and serve a page to watch and fly it");
  a->cmd->add_option("config", a->config, "Scenario YAML file")->required();
  a->cmd->add_option("--port", a->port, "TCP port (0: any free port; the address is printed)")
      ->check(CLI::Range(0, 65535));
  a->cmd->add_option("--host", a->host,
                     "Address to listen on (default 127.0.0.1: this machine only)");
  a->cmd
      ->add_option("--time-scale", a->time_scale,
                   "Simulated seconds per wall-clock second (the page changes it too)")
      ->check(CLI::Range(0.01, 1000.0));
  a->cmd->add_option("--record", a->record,
                     "Write the session's commands here at the end (a --commands file)");
  a->cmd->add_flag("--json", a->json, "Print the final metrics as JSON (as sim --json)");
  a->cmd->add_flag("--stay", a->stay, "After the run, keep serving the final state until Ctrl-C");
  a->cmd->add_flag("--no-wait", a->no_wait,
                   "Start the clock at once instead of when the first page connects");
  a->cmd->add_flag("--paused", a->paused, "Start paused (the page resumes or steps)");
  a->cmd
      ->add_option("--max-streams", a->max_streams,
                   "Event streams (pages) served at once; one more is refused with 503")
      ->check(CLI::Range(1, 256));
}

void AddFalsifyCommand(CLI::App& app, FalsifyArgs* a) {
  a->cmd = app.add_subcommand(
      "falsify",
      "Search a campaign's draws for runs that violate one requirement (CMA-ES on its margin)");
  a->cmd->add_option("campaign", a->campaign, "Campaign YAML file")->required();
  a->cmd
      ->add_option("--requirement", a->requirement,
                   "The requirement to violate: 1-based, in the campaign's requirements order")
      ->required();
  a->cmd->add_option("--runs", a->runs, "Budget: runs the search flies (>= 1)")->required();
  a->cmd->add_option("--out", a->out, "Output directory (runs.db, result.json, failure-K.yaml)")
      ->required();
  a->cmd->add_option("--seed", a->seed, "Seed of the search (default 1)");
  a->cmd->add_option("--top", a->top, "Distinct failures to return (default 5)");
  a->cmd->add_option("--method", a->method,
                     "cmaes (CMA-ES with IPOP restarts, the default) or cem (cross-entropy)");
  a->cmd->add_option("--threads", a->threads, "OpenMP threads (default: all cores)")
      ->check(CLI::Range(0, 4096));
  a->cmd->add_option("--baseline", a->baseline,
                     "A store of the campaign's own runs (wingman mc) to read random sampling "
                     "from, instead of flying them");
  a->cmd->add_flag("--quiet", a->quiet, "No progress lines");
}

}  // namespace wingman::cli
