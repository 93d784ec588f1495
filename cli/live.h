#pragma once
// The live subcommand of the wingman program: wingman live CONFIG flies a scenario paced to
// the wall clock and serves a page (map, metrics, strip charts, controls) on localhost.
// docs/LIVE.md describes the page, the keys and the protocol.

#include <CLI/CLI.hpp>
#include <string>

namespace wingman::cli {

struct LiveArgs {
  CLI::App* cmd{nullptr};
  std::string config;
  std::string host{"127.0.0.1"};
  int port{8765};          ///< 0: any free port (the one chosen is printed)
  double time_scale{1.0};  ///< simulated seconds per wall-clock second
  std::string record;      ///< write the session's commands here at the end
  bool json{false};        ///< final metrics as JSON (what `sim --json` prints)
  bool stay{false};        ///< keep serving the final state after the run until SIGINT
  bool no_wait{false};     ///< start the clock at once instead of at the first page
  bool paused{false};      ///< start paused (the page resumes or steps)
  int max_streams{64};     ///< event streams served at once; one more gets 503
};
void AddLiveCommand(CLI::App& app, LiveArgs* args);
/// Runs a parsed `live`; throws ConfigError on a bad scenario file.
int RunLive(const LiveArgs& args);

}  // namespace wingman::cli
