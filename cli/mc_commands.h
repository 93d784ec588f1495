#pragma once
// The Monte-Carlo subcommands of the wingman program: mc, stats, export, replay, merge, verify.
// Declaring them (AddMcCommands, commands.cpp) needs CLI11 only, so the front program that
// does not run them parses them too; running them (RunMcCommands, mc_commands.cpp) needs the
// Monte-Carlo library and is linked into wingman-mc and wingman-mpi only.

#include <CLI/CLI.hpp>
#include <string>
#include <vector>

namespace wingman::cli {

/// What the subcommands' options are bound to.
struct McArgs {
  std::string campaign, out, shard = "1/1", junit, store, format_csv, out_file, trace,
                             table = "runs";
  std::vector<std::string> inputs;
  int threads = 0;
  long run = -1;
  bool rerun_failed = false, gate = false, quiet = false, json = false, csv = false,
       as_json = false, mpi = false, schema = false;
  double fraction = 0.01;
};
/// The one set of them (CLI11 binds options to these; the program parses once).
McArgs& McArguments();

struct McCommands {
  CLI::App *mc, *stats, *exporter, *replay, *merge, *verify;
  /// True when one of these subcommands was parsed.
  [[nodiscard]] bool Given() const {
    return *mc || *stats || *exporter || *replay || *merge || *verify;
  }
};
/// Adds the subcommands to `app`, their options bound to McArguments().
McCommands AddMcCommands(CLI::App& app);
/// Runs the one parsed; -1 when none of them was given.
int RunMcCommands(const McCommands& cmds);

}  // namespace wingman::cli
