#pragma once
// The falsification subcommand: wingman falsify CAMPAIGN --requirement N --runs BUDGET --out DIR
// (docs/ANALYSIS.md).

#include <CLI/CLI.hpp>
#include <cstdint>
#include <string>

namespace wingman::cli {

struct FalsifyArgs {
  CLI::App* cmd{nullptr};
  std::string campaign, out, baseline, method{"cmaes"};
  int requirement{0};
  long runs{0};
  std::uint64_t seed{1};
  int top{5};
  int threads{0};
  bool quiet{false};
};
void AddFalsifyCommand(CLI::App& app, FalsifyArgs* args);
/// Runs a parsed `falsify`: 0 when it found a failure, 1 when none in the budget, 2 on bad
/// input, 4 when the output could not be written.
int RunFalsify(const FalsifyArgs& args);

}  // namespace wingman::cli
