#pragma once
// The sensitivity subcommand: wingman sensitivity CAMPAIGN --metric M --runs N --out DIR
// (docs/ANALYSIS.md). Its options are declared here, inline, so that every program parses the
// same command line; the wingman-analysis helper runs it.

#include <CLI/CLI.hpp>
#include <cstdint>
#include <string>

namespace wingman::cli {

struct SensitivityArgs {
  CLI::App* cmd{nullptr};
  std::string campaign, out, metric, requirement;
  long runs{0};
  std::uint64_t seed{1};
  int threads{0};
  std::string first{"mauntz-kucherenko"}, total{"jansen"};
  int bootstrap{0};
  bool quiet{false};
};

inline void AddSensitivityCommand(CLI::App& app, SensitivityArgs* a) {
  a->cmd = app.add_subcommand(
      "sensitivity",
      "First- and total-order Sobol indices of a metric or margin over a campaign's inputs "
      "and its disturbances (OpenTURNS), from a Saltelli design of N (d + 2) runs");
  a->cmd->add_option("campaign", a->campaign, "Campaign YAML file")->required();
  a->cmd->add_option("--metric", a->metric, "A metric column (min_separation_m, ...)");
  a->cmd->add_option("--requirement", a->requirement,
                     "Instead of --metric: a requirement's margin (its number in the "
                     "campaign, from 1, or an event class: collision, ...)");
  a->cmd->add_option("--runs", a->runs, "N, the design's base rows: it flies N (d + 2) runs")
      ->required()
      ->check(CLI::Range(2L, 10'000'000L));
  a->cmd->add_option("--out", a->out, "Directory for runs.db, ab-<i>.db and result.json")
      ->required();
  a->cmd->add_option("--seed", a->seed, "Seed of the design's points (default 1)");
  a->cmd->add_option("--threads", a->threads, "Worker threads (default: all cores)")
      ->check(CLI::Range(1, 4096));
  a->cmd
      ->add_option("--first-order", a->first,
                   "First-order estimator: mauntz-kucherenko (default), saltelli, jansen, "
                   "martinez")
      ->check(CLI::IsMember({"saltelli", "jansen", "martinez", "mauntz-kucherenko"}));
  a->cmd
      ->add_option("--total-order", a->total,
                   "Total-order estimator: jansen (default), saltelli, martinez, "
                   "mauntz-kucherenko")
      ->check(CLI::IsMember({"saltelli", "jansen", "martinez", "mauntz-kucherenko"}));
  a->cmd
      ->add_option("--bootstrap", a->bootstrap,
                   "Bootstrap intervals from this many resamples (default 0: asymptotic)")
      ->check(CLI::Range(0, 100000));
  a->cmd->add_flag("--quiet", a->quiet, "No progress lines");
}

/// Runs a parsed `sensitivity`: 0, 2 on bad input (ConfigError, a bad option, an output the
/// design cannot use), 4 when the output cannot be written.
int RunSensitivity(const SensitivityArgs& a);

}  // namespace wingman::cli
