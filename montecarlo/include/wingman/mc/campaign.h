#pragma once
/// Campaign files: a base scenario, a number of runs, a seed, dispersions of any numeric value
/// of the scenario by its key path, generators of random content, disturbances and
/// requirements. Sampling run i is a pure function of (campaign, i). Format: docs/MONTECARLO.md.

#include <cstdint>
#include <optional>
#include <set>
#include <span>
#include <string>
#include <vector>

#include "wingman/scenario.h"

namespace wingman::mc {

enum class Distribution { kUniform, kNormal, kTruncatedNormal, kLogUniform, kUniformInt, kChoice };

/// One dispersion: a scenario key path (`leader.heading_deg`, `schedule[1].time_s`,
/// `world.obstacles[0].velocity_ned_mps`) and a distribution per component.
struct Dispersion {
  std::string path;
  Distribution dist{Distribution::kUniform};
  int components{1};                 ///< 1 for a number, n for a list of n numbers
  std::vector<double> p1, p2;        ///< min/max or mean/sd, one per component
  std::vector<double> lo, hi;        ///< truncation bounds (truncated normal)
  std::vector<std::string> choices;  ///< YAML texts (choice)
  std::string origin;                ///< file:line of the entry
  int line{0};                       ///< of the entry in the campaign file
};

struct Range {
  double min{0}, max{0};
};

/// A random number of spheres in a box of the NED frame, some moving.
struct ObstacleGenerator {
  int line{0};  ///< of `generators.obstacles` in the campaign file
  int count_min{0}, count_max{0};
  Range north_m, east_m, altitude_m, radius_m{10, 30}, tolerance_m{10, 30};
  double moving_probability{0};
  Range speed_mps{0, 0}, course_deg{0, 360};
};

/// A random sequence of shape changes at random times.
struct ShapeGenerator {
  int line{0};  ///< of `generators.shapes`
  int count_min{0}, count_max{0};
  Range time_s;
  std::vector<std::string> shapes;
};

/// Random leader heading changes (with a vertical speed) at random times.
struct ManoeuvreGenerator {
  int line{0};  ///< of `generators.manoeuvres`
  int count_min{0}, count_max{0};
  Range time_s, heading_change_deg{-90, 90}, vertical_speed_mps{0, 0};
};

/// Which events of a class a requirement or a breakdown counts (docs/MONTECARLO.md). Empty
/// fields select everything; `who` defaults to the followers for the classes an aircraft has
/// on its own (no-fly entries, obstacle contacts, stalls): the leader's own track is reported
/// apart, never against the followers.
struct EventSelector {
  std::string who;     ///< leader, followers, any, F<k> (for pair classes: a member)
  std::string pair;    ///< leader-follower, follower-follower, any, or a pair (F1-F3, leader-F2)
  std::string phase;   ///< join_up, steady, leader_turn, shape_change, avoidance[:NAME]
  std::string object;  ///< an obstacle's or zone's name
  std::vector<std::string> while_;  ///< circumstances at the start, all must hold
  [[nodiscard]] bool empty() const {
    return who.empty() && pair.empty() && phase.empty() && object.empty() && while_.empty();
  }
  /// "who=followers while=leader_outside", "" when empty.
  [[nodiscard]] std::string Text() const;
};

/// The event classes of the statistics (metric names of requirements) and the simulator's
/// event kind each counts: collision, separation_below_threshold, nfz_incursion,
/// obstacle_contact, stalled, envelope_exit, non_finite, formation_unreached (a run with a
/// shape ordered after the start that some follower had not held when its window closed).
struct EventClass {
  const char* metric;
  const char* kind;
  bool pair;  ///< a pair's event (else one aircraft's)
  const char* default_who;
  /// Counted over the runs that flew to their end with a shape ordered after the start (the
  /// others cannot miss one), else over every run that was simulated.
  bool of_ordering_runs{false};
};
inline constexpr EventClass kEventClasses[] = {
    {"collision", "collision", true, ""},
    {"separation_below_threshold", "separation", true, ""},
    {"nfz_incursion", "nfz_entry", false, "followers"},
    {"obstacle_contact", "obstacle_contact", false, "followers"},
    {"stalled", "stall", false, "followers"},
    {"envelope_exit", "envelope_exit", false, ""},
    {"non_finite", "non_finite", false, ""},
    {"formation_unreached", "formation_unreached", false, "followers", true},
};
/// The class of a metric name, or nullptr.
[[nodiscard]] const EventClass* FindEventClass(const std::string& metric);
/// The shares of runs that are not event classes (ComputeStats): `failed`, any status but ok,
/// over all runs.
inline constexpr const char* kRunShares[] = {"failed"};
/// Whether a metric name is a probability: an event class or a share of runs.
[[nodiscard]] bool IsProbability(const std::string& metric);

/// A threshold on a campaign statistic; drives `--gate`.
struct Requirement {
  std::string metric;  ///< a metric column, an event class (collision, nfz_incursion, ...), failed
  std::string stat;    ///< mean, p1 ... p99, p1_lower95 ..., probability, probability_upper95 ...
  std::optional<double> min, max;
  EventSelector select;  ///< event classes only
  std::string origin;
  /// `estimate: {method: subset|crude, runs_per_level: N | runs: N}` on a probability: the
  /// requirement is checked by `wingman estimate --gate` (docs/ANALYSIS.md), not by `mc --gate`.
  struct Estimate {
    std::string method;  ///< subset or crude
    long runs{0};        ///< subset: runs per level; crude: runs
  };
  std::optional<Estimate> estimate{};
};

/// Test hooks: runs that throw, go NaN, hang (until the wall-clock budget) or crash the
/// process (abort), to prove the runner records them and carries on.
struct TestFaults {
  std::set<long> throw_runs, nan_runs, hang_runs, crash_runs;
};

/// A number set at a scenario key path after the dispersions and before the generators, in
/// the file's units (the tuner's candidate gains). It replaces a dispersion of the same path.
struct Override {
  std::string path;
  double value{0};
  std::string origin{"override"};  ///< file:line, for messages
  std::string file;                ///< where it was written (campaign or tuning job), ...
  int line{0};                     ///< ... on which line ...
  std::string key;                 ///< ... under which key: the place an error names
  std::string text;                ///< when not empty, written as this scalar instead of value
};

struct CampaignSpec {
  std::string file;           ///< as given
  std::string text;           ///< the exact campaign file
  std::string scenario_file;  ///< resolved path of the base scenario
  std::string scenario_text;  ///< its exact text
  std::string hash;           ///< of both texts (FNV-1a 64, hex)
  std::string name;
  long runs{0};
  std::uint64_t seed{0};
  bool latin_hypercube{false};
  std::vector<Dispersion> dispersions;
  std::optional<ObstacleGenerator> obstacles;
  std::optional<ShapeGenerator> shapes;
  std::optional<ManoeuvreGenerator> manoeuvres;
  std::string disturbances_yaml;  ///< merged into each run's scenario as `disturbances`
  /// The campaign's line of each key of its `disturbances` (the block's own first), so that a
  /// value the scenario refuses is reported there.
  std::vector<std::pair<std::string, int>> disturbance_lines;
  std::vector<Override> overrides;  ///< `overrides:`, set in every run after the draws
  std::vector<Requirement> requirements;
  /// `statistics.separation_threshold_m`: written into every run's scenario as
  /// `metrics.separation_distance_m` (the separation events); unset, the scenario's applies.
  std::optional<double> separation_threshold_m;
  double wall_budget_s{60};
  long max_steps{0};
  TestFaults faults;
};

/// Reads a campaign file and its base scenario; checks every dispersion path against the
/// scenario by sampling run 0. Throws ConfigError naming file, line and key.
[[nodiscard]] CampaignSpec LoadCampaign(const std::string& path);
/// The same from stored texts (replay, resume checks). `file` names it in messages.
[[nodiscard]] CampaignSpec ParseCampaign(const std::string& text, const std::string& file,
                                         const std::string& scenario_file,
                                         const std::string& scenario_text);

/// Latin-hypercube strata of the continuous dispersions: one permutation of the run ids per
/// component, drawn once per campaign from (seed, component).
struct LatinHypercube {
  std::vector<std::vector<std::uint32_t>> strata;  ///< [component][run]
};
[[nodiscard]] LatinHypercube MakeLatinHypercube(const CampaignSpec& c);

/// One concrete run: the scenario and the values that were drawn for it (JSON text).
struct SampledRun {
  ScenarioSpec scenario;
  std::string dispersed_json;
  /// Whether its numbers were set on the thread's read scenario for its choices (the typed
  /// route) rather than written into the scenario tree and parsed (docs/MONTECARLO.md,
  /// "Sampling"): the same scenario either way.
  bool typed{false};
};
/// The campaign as a function of a point of the unit cube (docs/MONTECARLO.md, "The unit
/// cube"): what falsify, estimate and sensitivity search and sample. Each draw of a run is one
/// coordinate: a dispersion's components (one for a choice) in the file's order, then each
/// generator's block: its count, then a fixed number per entry up to its largest count. The
/// run's disturbances are not coordinates: they are the streams of its run id.
struct UnitGroup {
  std::string name;  ///< the dispersion's path, or generators.obstacles (.shapes, .manoeuvres)
  int offset{0}, size{0};
};
struct UnitCube {
  std::vector<UnitGroup> groups;
  int dims{0};
};
inline constexpr int kObstacleCoordinates = 8;   ///< north, east, altitude, radius, tolerance,
                                                 ///< moving, speed, course
inline constexpr int kShapeCoordinates = 2;      ///< time, shape
inline constexpr int kManoeuvreCoordinates = 3;  ///< time, heading change, vertical speed
[[nodiscard]] UnitCube UnitCubeOf(const CampaignSpec& c);
/// The point a run was sampled at (its dispersed JSON's `unit`), empty for a campaign's run.
[[nodiscard]] std::vector<double> UnitOf(const std::string& dispersed_json);

/// Samples run `run`, then applies `overrides`. Throws ConfigError when the dispersed scenario
/// is invalid. With `unit` (UnitCubeOf's dims coordinates, each in (0, 1)), the draws are its
/// coordinates instead of the run's streams (no Latin hypercube): the same distribution when
/// the point is uniform. The run id still keys the disturbance streams.
[[nodiscard]] SampledRun SampleRun(const CampaignSpec& c, const LatinHypercube& lhs, long run,
                                   const std::vector<Override>& overrides = {},
                                   std::span<const double> unit = {});

/// The scenario file of SampleRun's run (the same arguments): the run's writes into the
/// scenario tree (the tree route), with the campaign's separation threshold and the run's
/// disturbance key (`random: {seed, run}`), so that `wingman sim` of the file flies that run bit
/// for bit.
[[nodiscard]] std::string SampledScenarioYaml(const CampaignSpec& c, const LatinHypercube& lhs,
                                              long run, const std::vector<Override>& overrides,
                                              std::span<const double> unit);

/// The log density of value `x` of component `component` under a dispersion's distribution
/// (per unit of the value); a uniform integer's or a choice's log probability (x unused).
[[nodiscard]] double LogDensity(const Dispersion& d, int component, double x);
/// The log likelihood of the draws a point of the unit cube makes: LogDensity of each
/// dispersion's value, plus each generator's count and drawn entries (uniform ranges, the
/// moving flag, the shape) as their densities or probabilities. Throws std::invalid_argument
/// on a point of the wrong size.
[[nodiscard]] double DrawLogDensity(const CampaignSpec& c, std::span<const double> unit);

/// FNV-1a 64-bit of a text, as 16 hex digits.
[[nodiscard]] std::string Fnv1a64(const std::string& text);

}  // namespace wingman::mc
