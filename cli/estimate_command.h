#pragma once
// The estimation subcommand: wingman estimate CAMPAIGN --event E --out DIR (docs/ANALYSIS.md).
// The options are parsed by every program (inline here: the front links no analysis library);
// RunEstimate is in the wingman-analysis helper.

#include <CLI/CLI.hpp>
#include <string>

namespace wingman::cli {

struct EstimateArgs {
  CLI::App* cmd{nullptr};
  std::string campaign, event, method{"subset"}, out;
  int requirement{-1};
  long runs{0};   // 0: 1000 per level (subset), 10000 (crude)
  long seed{-1};  // -1: the campaign's seed
  int max_levels{12};
  int threads{0};
  bool gate{false};
  bool quiet{false};
};

inline void AddEstimateCommand(CLI::App& app, EstimateArgs* a) {
  a->cmd = app.add_subcommand(
      "estimate",
      "The probability of an event with its CoV and 95 % interval, by subset simulation on "
      "its margin (or crude sampling)");
  a->cmd->add_option("campaign", a->campaign, "Campaign YAML file")->required();
  a->cmd->add_option("--event", a->event,
                     "Event class (collision, separation_below_threshold, nfz_incursion, "
                     "obstacle_contact, ...) or failed");
  a->cmd
      ->add_option("--requirement", a->requirement,
                   "The campaign's requirement N (0-based, requirements[N]): its selection")
      ->check(CLI::Range(0, 100000));
  a->cmd->add_option("--method", a->method, "subset (default) or crude")
      ->check(CLI::IsMember({"subset", "crude"}));
  a->cmd
      ->add_option("--runs", a->runs,
                   "subset: runs per level (default 1000, a multiple of 10); crude: runs "
                   "(default 10000)")
      ->check(CLI::Range(1L, 1'000'000'000L));
  a->cmd->add_option("--seed", a->seed, "Seed of the points (default: the campaign's seed)")
      ->check(CLI::Range(0L, 9'000'000'000'000'000'000L));
  a->cmd
      ->add_option("--max-levels", a->max_levels,
                   "subset: levels beyond the first before giving up (default 12)")
      ->check(CLI::Range(1, 100));
  a->cmd->add_option("--out", a->out, "Directory for runs.db and result.json")->required();
  a->cmd->add_option("--threads", a->threads, "OpenMP threads (default: all cores)")
      ->check(CLI::Range(1, 4096));
  a->cmd->add_flag("--gate", a->gate,
                   "Estimate the campaign's requirements that carry an estimate option; exit 1 "
                   "when one fails");
  a->cmd->add_flag("--quiet", a->quiet, "No progress lines");
}
/// Runs a parsed `estimate`; throws ConfigError on a bad campaign file.
int RunEstimate(const EstimateArgs& args);

}  // namespace wingman::cli
