#pragma once
/// Strict YAML loading of scenarios: SI units, angles in degrees in files (radians inside).
/// Unknown keys, wrong types, missing required values and out-of-range values are errors that
/// name the file, line, key and what was expected. The schema is in docs/CONFIG.md.

#include <stdexcept>
#include <string>

#include "wingman/scenario.h"

namespace YAML {
class Node;
}

namespace wingman {

/// A rejected configuration. what() reads "FILE:LINE: KEY: expected ..., got ...".
class ConfigError : public std::runtime_error {
 public:
  ConfigError(std::string file, int line, std::string key, const std::string& message);
  const std::string& file() const { return file_; }
  int line() const { return line_; }  ///< 1-based; 0 when unknown
  const std::string& key() const { return key_; }
  const std::string& message() const { return message_; }  ///< without file, line and key

 private:
  std::string file_;
  int line_;
  std::string key_;
  std::string message_;
};

/// Parses a scenario from YAML text; `file` names it in messages. Throws ConfigError.
[[nodiscard]] ScenarioSpec ParseScenario(const std::string& yaml_text, const std::string& file);

/// Parses a scenario from an already loaded YAML tree.
[[nodiscard]] ScenarioSpec ParseScenarioNode(const YAML::Node& root, const std::string& file);

/// ParseScenarioNode but for the last step, SortSchedule: the schedule in the file's order,
/// as sampling sets keys on it (wingman/scenario_keys.h) before it sorts.
[[nodiscard]] ScenarioSpec ReadScenarioNode(const YAML::Node& root, const std::string& file);

/// Sorts the schedule by time, stably (the file's order among equal times).
void SortSchedule(ScenarioSpec& s);

/// Reads and parses a scenario file. Throws ConfigError (also when the file cannot be read).
[[nodiscard]] ScenarioSpec LoadScenarioFile(const std::string& path);

/// Parses one run-time command, a YAML flow mapping with the keys of a schedule entry, e.g.
/// `time_s: 20, heading_deg: 180, turn: right, shape: line_astern` (braces optional).
/// `source` and `line` locate it in messages. Throws ConfigError.
[[nodiscard]] ScheduleEntry ParseCommand(const ScenarioSpec& s, const std::string& text,
                                         const std::string& source, int line);

}  // namespace wingman
