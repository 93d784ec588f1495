#pragma once
/// Scenario keys resolved once into setters of a read ScenarioSpec: how a campaign's draws and
/// overrides reach each run's scenario without YAML text (docs/MONTECARLO.md, "Sampling").
/// The setters and checks give the scenario, and refuse a value with the message, that
/// ParseScenarioNode gives for the tree with the value written into it.

#include <array>
#include <cstddef>
#include <optional>
#include <span>
#include <string>

#include "wingman/scenario.h"

namespace YAML {
class Node;
}

namespace wingman {

/// A number (or a list of three) of a scenario at a key path, resolved against the tree the
/// scenario was read from (ReadScenarioNode).
struct ScenarioKey {
  std::string key;          ///< the path as the parser's messages spell it
  int row{-1};              ///< of the key table (scenario_keys.cpp)
  std::size_t index{0};     ///< the list entry the key is in (schedule[i], world.obstacles[i] ...)
  int component{-1};        ///< one number of a list value (`caps_mps[1]`); -1: the whole value
  int components{1};        ///< how many numbers a write gives
  bool apf_checked{false};  ///< the tree's scenario is checked as an APF one
  bool followers_from_leader{false};  ///< the tree has no follower_initial
  std::optional<double> tolerance_m;  ///< the obstacle's or zone's tolerance_m in the tree
  bool repulsive_given{false};        ///< ... whether it gives repulsive_radius_m
  bool cap_given{false};              ///< apf.radius.r_min_*: the tree gives its r_max_*_cap_m
};

/// The setter of the number(s) at `path` (canonical: `world.obstacles[0].radius_m`) for the
/// scenario read from `root`, a write giving `components` of them; nullopt when sampling does
/// not set that key on the typed scenario (docs/MONTECARLO.md, "Sampling": a key that changes
/// how others are read, such as spacing_m or airframe, or a place the tree lacks).
[[nodiscard]] std::optional<ScenarioKey> ResolveScenarioKey(const YAML::Node& root,
                                                            const std::string& path,
                                                            int components);

/// One write of a run: its resolved key and its numbers, in the file's units.
struct KeyWrite {
  const ScenarioKey* key{nullptr};
  std::array<double, 3> v{};
};

/// Sets the writes, in turn, on `s` (read by ReadScenarioNode from the keys' tree).
void SetScenarioKeys(ScenarioSpec& s, std::span<const KeyWrite> writes);

/// After SetScenarioKeys (and any generated entries): what the parse of the tree holding the
/// written values would check and derive, on `s`. Each key's value against its range in the
/// final scenario, then what depends on the keys: repulsive radii, followers started from
/// the leader, the time steps, the APF period, the latency, the schedule's times, the route's
/// legs. Throws ConfigError(file, 0, key, message) with the parser's message.
void FinishScenarioKeys(ScenarioSpec& s, std::span<const KeyWrite> writes, const std::string& file);

/// A generated obstacle, appended to world.obstacles as the parser reads `{north_m, east_m,
/// altitude_m, radius_m, tolerance_m[, velocity_ned_mps]}`, named `obstacles[i]`. Throws
/// ConfigError(file, 0, key, ...) as the parser would.
void AppendObstacle(ScenarioSpec& s, double north_m, double east_m, double altitude_m,
                    double radius_m, double tolerance_m,
                    const std::optional<Vec3>& velocity_ned_mps, const std::string& file);

/// A generated schedule entry `{time_s, shape: NAME}` (a built-in shape), appended as the
/// parser reads it. Throws ConfigError(file, 0, key, ...).
void AppendShapeEntry(ScenarioSpec& s, double time_s, const std::string& shape,
                      const std::string& file);

/// A generated schedule entry `{time_s, mode: heading_variable_altitude, heading_deg,
/// vertical_speed_mps}`, appended as the parser reads it. Throws ConfigError(file, 0, key, ...).
void AppendHeadingEntry(ScenarioSpec& s, double time_s, double heading_deg,
                        double vertical_speed_mps, const std::string& file);

}  // namespace wingman
