#pragma once
// The Monte-Carlo subcommands of the wingman program: mc, stats, export, replay, merge, verify.

#include <CLI/CLI.hpp>

namespace wingman::cli {

/// Adds the subcommands to `app`; returns a function that runs the one parsed, or -1 when
/// none of them was given.
struct McCommands {
  CLI::App *mc, *stats, *exporter, *replay, *merge, *verify;
  int Run();
};
McCommands AddMcCommands(CLI::App& app);

}  // namespace wingman::cli
