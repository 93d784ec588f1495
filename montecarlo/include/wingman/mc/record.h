#pragma once
/// One stored run: its status, the values drawn for it and every metric, flattened to the
/// fixed set of columns a campaign file holds.

#include <array>
#include <string>
#include <vector>

#include "wingman/sim.h"

namespace wingman::mc {

/// Metric columns, in storage order. NaN (stored as NULL) where a metric does not apply.
inline constexpr std::array<const char*, 20> kMetricColumns = {"end_time_s",
                                                               "steps",
                                                               "min_separation_m",
                                                               "collisions",
                                                               "rms_formation_error_m",
                                                               "peak_bank_deg",
                                                               "peak_load_factor",
                                                               "saturation_fraction",
                                                               "formations_commanded",
                                                               "formations_reached",
                                                               "time_to_formation_max_s",
                                                               "time_to_formation_mean_s",
                                                               "obstacle_min_clearance_m",
                                                               "obstacle_contacts",
                                                               "no_fly_min_clearance_m",
                                                               "no_fly_time_inside_s",
                                                               "no_fly_max_depth_m",
                                                               "stalled",
                                                               "envelope_exits",
                                                               "non_finite"};

/// One stored event (the `events` table; fields as `Event`, names as text).
struct EventRow {
  std::string kind;    ///< EventKindName
  int a{0}, b{-1};     ///< aircraft (0 leader); b the pair's second, else -1
  std::string object;  ///< the obstacle's or zone's name, else empty
  double start_s{0}, duration_s{0}, worst{0}, worst_time_s{0};
  std::array<double, 3> where_ned_m{}, where_leader_m{};
  std::string phase;         ///< PhaseName
  std::string phase_object;  ///< avoidance: the obstacle's or zone's name
  bool leader_inside{false}, slot_inside{false}, link_stale{false}, link_dropped{false},
      saturated{false}, leader_turning{false};
  double link_age_s{0};
};

/// The least separation of one pair over the run (the `pairs` table).
struct PairRow {
  int a{0}, b{0};
  double min_m{0}, time_s{0};
};

/// One aircraft's clearance to one obstacle or zone (the `clearances` table).
struct ClearanceRow {
  int aircraft{0};
  bool zone{false};
  std::string object;
  double min_m{0}, time_s{0}, inside_s{0};
};

struct RunRecord {
  long run_id{0};
  std::string status;  ///< ok, non_finite, envelope, stalled, step_budget, timeout, error, crashed
  std::string message;
  double wall_s{0};
  std::string dispersed_json{"{}"};
  std::array<double, kMetricColumns.size()> metrics{};
  std::vector<EventRow> events;  ///< in the order the simulator closed them
  std::vector<PairRow> pairs;
  std::vector<ClearanceRow> clearances;
};

/// "leader", "F2", or a pair "leader-F2", "F1-F3".
[[nodiscard]] std::string WhoLabel(int a, int b);

/// Flattens a simulation result into the metric columns and the event, pair and clearance
/// rows (names from `s`, the run's scenario).
[[nodiscard]] RunRecord MakeRecord(long run_id, const ScenarioSpec& s, const RunResult& r,
                                   double wall_s, const std::string& dispersed_json);
/// A run that produced no simulation result (exception, crash).
[[nodiscard]] RunRecord FailedRecord(long run_id, const std::string& status,
                                     const std::string& message, double wall_s,
                                     const std::string& dispersed_json);

/// Byte serialisation (exact doubles), for pipes between processes and MPI messages.
[[nodiscard]] std::string Serialize(const RunRecord& r);
/// Returns false on a truncated or malformed buffer.
bool Deserialize(const std::string& bytes, RunRecord* r);
/// Records one after the other, each Serialize'd after its length (8 bytes, least significant
/// first): a batch's records in one message (the MPI runner's).
[[nodiscard]] std::string SerializeBatch(const std::vector<RunRecord>& records);
/// The records of a SerializeBatch message; false on a truncated or malformed one (a length
/// past its end, a record that does not read back), with `out` then holding those before it.
bool DeserializeBatch(const std::string& bytes, std::vector<RunRecord>* out);

/// FNV-1a 64 (hex) of the record's exact values as a store holds them (wall time included; a
/// NaN as NULL, a zero without its sign): what the store's `checksum` column keeps.
[[nodiscard]] std::string Checksum(const RunRecord& r);

/// True when two records are the same to the bit (wall time excluded: it is a measurement).
[[nodiscard]] bool SameBits(const RunRecord& a, const RunRecord& b, std::string* first_difference);

}  // namespace wingman::mc
