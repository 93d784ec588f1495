#pragma once
// The scenario reader's checks across keys, shared by the parser (config.cpp) and the typed
// setters of sampling (scenario_keys.cpp), so that both refuse a value with the same message.
// Internal to wingman_core.

#include <optional>
#include <string>

#include "wingman/scenario.h"

namespace YAML {
class Node;
}

namespace wingman::detail {

/// Whether duration_s is 1 to 1e8 whole steps of dt_s; the message when not.
[[nodiscard]] std::optional<std::string> StepsError(const ScenarioSpec& s);
/// StepsError as a ConfigError at `at` (key duration_s).
void CheckSteps(const ScenarioSpec& s, const YAML::Node& at, const std::string& file);
/// Whether an APF scenario's latency is a whole number of APF periods; the message when not.
[[nodiscard]] std::optional<std::string> LatencyError(const ScenarioSpec& s);
/// Whether CheckApf applies: the APF law, or an `apf` section in `root`.
[[nodiscard]] bool ApfChecked(const ScenarioSpec& s, const YAML::Node& root);
/// The APF rate against dt_s and duration_s, and the grid's size (keys apf.rate_hz, apf.grid).
void CheckApf(const ApfSpec& a, const ScenarioSpec& s, const YAML::Node& at,
              const std::string& file);
/// Every slot of `shape` inside the APF grid less two spacings (key `key`).
void CheckSlotsInGrid(const ApfSpec& a, const FormationShape& shape, const YAML::Node& at,
                      const std::string& file, const std::string& key);
/// A heading manoeuvre refused for a leader flown on a route (key `key` + heading_deg).
void CheckNoHeadingOnRoute(const ScenarioSpec& s, const ScheduleEntry& e, const std::string& file,
                           int line, const std::string& key);
/// The followers' initial states in their slots of the initial shape, flying as the leader
/// does: what a scenario without `follower_initial` starts with.
void FollowersFromLeader(ScenarioSpec& s);
/// Key `k` of leader_guidance against its mode (waypoints and the route's keys for a route,
/// bank_deg for track and route).
void CheckGuidanceKey(const LeaderGuidance& lg, const std::string& k, const YAML::Node& at,
                      const std::string& file);
/// Every leg of the route at least 1 m long, the first from the leader's initial position;
/// `waypoints` (the file's list, or null) gives the lines.
void CheckLegs(const ScenarioSpec& s, const YAML::Node* waypoints, const std::string& file);

}  // namespace wingman::detail
