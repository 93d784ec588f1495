#pragma once
/// One stored run: its status, the values drawn for it and every metric, flattened to the
/// fixed set of columns a campaign file holds.

#include <array>
#include <limits>
#include <span>
#include <string>
#include <string_view>
#include <variant>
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

/// The index of a metric column in kMetricColumns; kMetricColumns.size() for none.
[[nodiscard]] constexpr std::size_t MetricIndex(std::string_view name) {
  for (std::size_t i = 0; i < kMetricColumns.size(); ++i) {
    if (name == kMetricColumns[i]) return i;
  }
  return kMetricColumns.size();
}

/// One stored event (the `events` table; fields as `Event`, names as text; kEventColumns).
struct EventRow {
  std::string kind;    ///< EventKindName
  std::string who;     ///< WhoLabel(a, b)
  int a{0}, b{-1};     ///< aircraft (0 leader); b the pair's second, else -1
  std::string object;  ///< the obstacle's or zone's name, a missed formation's shape, else empty
  double start_s{0}, duration_s{0}, worst{0}, worst_time_s{0};
  double final{std::numeric_limits<double>::quiet_NaN()};  ///< Event::final
  double north_m{0}, east_m{0}, down_m{0};                 ///< Event::where_ned_m
  double forward_m{0}, right_m{0}, below_m{0};             ///< Event::where_leader_m
  std::string phase;                                       ///< PhaseName
  std::string phase_object;  ///< avoidance: the obstacle's or zone's name
  bool leader_inside{false}, slot_inside{false}, link_stale{false}, link_dropped{false},
      saturated{false};
  double link_age_s{0};
  bool leader_turning{false};
  double sensed_s{std::numeric_limits<double>::quiet_NaN()};    ///< EventCircumstances'
  bool avoidable{false}, sensed_too_late{false};                ///< ... (obstacle contacts)
  double avoiding_s{std::numeric_limits<double>::quiet_NaN()};  ///< ... (formation_unreached)
  bool avoiding{false};
};

/// The circumstances an event records at its start (EventRow's flags), the words of a
/// requirement's `while:` (the flag, or its negation where it has one) and of the why-section.
/// `about` says what a scenario needs for it to mean something: zone (a no-fly zone), link (a
/// link with noise, latency or dropouts), dropout, obstacle (an APF follower's obstacle
/// contacts), formation (a follower's missed shape: `avoiding` is its window's), or nothing.
struct Circumstance {
  const char* name;
  const char* negation;  ///< nullptr: none
  bool EventRow::*flag;
  const char* about;
};
inline constexpr Circumstance kCircumstances[] = {
    {"leader_inside", "leader_outside", &EventRow::leader_inside, "zone"},
    {"slot_inside", "slot_outside", &EventRow::slot_inside, "zone"},
    {"link_stale", "link_fresh", &EventRow::link_stale, "link"},
    {"link_dropped", "link_received", &EventRow::link_dropped, "dropout"},
    {"saturated", "unsaturated", &EventRow::saturated, ""},
    {"leader_turning", "leader_straight", &EventRow::leader_turning, ""},
    {"avoidable", nullptr, &EventRow::avoidable, "obstacle"},
    {"sensed_too_late", nullptr, &EventRow::sensed_too_late, "obstacle"},
    {"avoiding", nullptr, &EventRow::avoiding, "formation"},
};
/// The circumstance a `while:` word names, with whether it is the negation; nullptr for none.
[[nodiscard]] inline const Circumstance* FindCircumstance(std::string_view word, bool* negated) {
  for (const Circumstance& c : kCircumstances) {
    if (word == c.name || (c.negation && word == c.negation)) {
      *negated = word != c.name;
      return &c;
    }
  }
  return nullptr;
}

/// The least separation of one pair over the run (the `pairs` table).
struct PairRow {
  int a{0}, b{0};
  std::string who;  ///< WhoLabel(a, b)
  double min_m{0}, time_s{0};
};

/// One aircraft's clearance to one obstacle or zone (the `clearances` table).
struct ClearanceRow {
  int aircraft{0};
  std::string who;          ///< AircraftLabel(aircraft)
  std::string object_kind;  ///< zone or obstacle
  std::string object;
  double min_m{0}, time_s{0}, inside_s{0};
};

/// One commanded shape of the run, the initial one first (the `formations` table).
struct FormationRow {
  std::string shape;
  double commanded_s{0};
  /// From the order until every follower held its slot (FormationReach); NaN: never.
  double reached_after_s{std::numeric_limits<double>::quiet_NaN()};
  std::string assignment;  ///< slot assignment: follower k's slot (1-based), "2 1 3"; else empty
};

/// One aircraft's or one pair's exposure over the run (the `exposure` table; Exposure): the
/// seconds of flight sampled, and of them those during which each circumstance and phase
/// held, as an event of that aircraft or pair would have had them.
struct ExposureRow {
  int a{0}, b{-1};  ///< as Exposure
  std::string who;  ///< WhoLabel(a, b)
  double flown_s{0};
  double leader_inside_s{0}, slot_inside_s{0}, link_stale_s{0}, link_dropped_s{0}, saturated_s{0},
      leader_turning_s{0};
  double avoidance_s{0}, shape_change_s{0}, join_up_s{0}, leader_turn_s{0}, steady_s{0};
};
/// ExposureRow's time of each Exposed, in its order.
inline constexpr double ExposureRow::*kExposedSeconds[kExposedCount] = {
    &ExposureRow::leader_inside_s, &ExposureRow::slot_inside_s,  &ExposureRow::link_stale_s,
    &ExposureRow::link_dropped_s,  &ExposureRow::saturated_s,    &ExposureRow::leader_turning_s,
    &ExposureRow::avoidance_s,     &ExposureRow::shape_change_s, &ExposureRow::join_up_s,
    &ExposureRow::leader_turn_s,   &ExposureRow::steady_s};

/// The record schema: one line per stored column of a run's child rows. The store's tables,
/// the record's byte form and checksum, `wingman export` (CSV and JSON, and its --schema) and
/// `wingman sim --json` all iterate over these; a column is added here and where its value is
/// computed. A text that is empty, and an aircraft index that is negative, is stored as NULL
/// (`nullable`); a NaN always is.
template <typename Row>
struct Column {
  const char* name;
  std::variant<std::string Row::*, int Row::*, double Row::*, bool Row::*> member;
  bool nullable{false};
};

inline const Column<EventRow> kEventColumns[] = {
    {"kind", &EventRow::kind},
    {"who", &EventRow::who},
    {"a", &EventRow::a},
    {"b", &EventRow::b, true},
    {"object", &EventRow::object, true},
    {"start_s", &EventRow::start_s},
    {"duration_s", &EventRow::duration_s},
    {"worst", &EventRow::worst},
    {"worst_time_s", &EventRow::worst_time_s},
    {"final", &EventRow::final},
    {"north_m", &EventRow::north_m},
    {"east_m", &EventRow::east_m},
    {"down_m", &EventRow::down_m},
    {"forward_m", &EventRow::forward_m},
    {"right_m", &EventRow::right_m},
    {"below_m", &EventRow::below_m},
    {"phase", &EventRow::phase},
    {"phase_object", &EventRow::phase_object, true},
    {"leader_inside", &EventRow::leader_inside},
    {"slot_inside", &EventRow::slot_inside},
    {"link_stale", &EventRow::link_stale},
    {"link_dropped", &EventRow::link_dropped},
    {"saturated", &EventRow::saturated},
    {"link_age_s", &EventRow::link_age_s},
    {"leader_turning", &EventRow::leader_turning},
    {"sensed_s", &EventRow::sensed_s},
    {"avoidable", &EventRow::avoidable},
    {"sensed_too_late", &EventRow::sensed_too_late},
    {"avoiding_s", &EventRow::avoiding_s},
    {"avoiding", &EventRow::avoiding},
};
inline const Column<PairRow> kPairColumns[] = {
    {"a", &PairRow::a},         {"b", &PairRow::b},           {"who", &PairRow::who},
    {"min_m", &PairRow::min_m}, {"time_s", &PairRow::time_s},
};
inline const Column<ClearanceRow> kClearanceColumns[] = {
    {"aircraft", &ClearanceRow::aircraft},
    {"who", &ClearanceRow::who},
    {"object_kind", &ClearanceRow::object_kind},
    {"object", &ClearanceRow::object},
    {"min_m", &ClearanceRow::min_m},
    {"time_s", &ClearanceRow::time_s},
    {"inside_s", &ClearanceRow::inside_s},
};
/// The columns of each Exposed are its name and `_s` (ExposedName: link_stale_s, join_up_s).
inline const Column<ExposureRow> kExposureColumns[] = {
    {"a", &ExposureRow::a},
    {"b", &ExposureRow::b, true},
    {"who", &ExposureRow::who},
    {"flown_s", &ExposureRow::flown_s},
    {"leader_inside_s", &ExposureRow::leader_inside_s},
    {"slot_inside_s", &ExposureRow::slot_inside_s},
    {"link_stale_s", &ExposureRow::link_stale_s},
    {"link_dropped_s", &ExposureRow::link_dropped_s},
    {"saturated_s", &ExposureRow::saturated_s},
    {"leader_turning_s", &ExposureRow::leader_turning_s},
    {"avoidance_s", &ExposureRow::avoidance_s},
    {"shape_change_s", &ExposureRow::shape_change_s},
    {"join_up_s", &ExposureRow::join_up_s},
    {"leader_turn_s", &ExposureRow::leader_turn_s},
    {"steady_s", &ExposureRow::steady_s},
};
inline const Column<FormationRow> kFormationColumns[] = {
    {"shape", &FormationRow::shape},
    {"commanded_s", &FormationRow::commanded_s},
    {"reached_after_s", &FormationRow::reached_after_s},
    {"assignment", &FormationRow::assignment, true},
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
  std::vector<FormationRow> formations;
  std::vector<ExposureRow> exposure;  ///< every aircraft, then every pair (Metrics::exposure)
};

/// One child table of a run: its name in the store and the JSON, its columns, its rows.
template <typename R>
struct Table {
  using Row = R;
  const char* name;
  std::span<const Column<R>> columns;
  std::vector<R> RunRecord::*rows;
};
/// Calls `f(table)` for each child table, in storage order: events, pairs, clearances,
/// formations, exposure.
template <typename F>
void ForEachTable(F&& f) {
  f(Table<EventRow>{"events", kEventColumns, &RunRecord::events});
  f(Table<PairRow>{"pairs", kPairColumns, &RunRecord::pairs});
  f(Table<ClearanceRow>{"clearances", kClearanceColumns, &RunRecord::clearances});
  f(Table<FormationRow>{"formations", kFormationColumns, &RunRecord::formations});
  f(Table<ExposureRow>{"exposure", kExposureColumns, &RunRecord::exposure});
}

/// "leader", "F2", or a pair "leader-F2", "F1-F3".
[[nodiscard]] inline std::string WhoLabel(int a, int b) {
  return b < 0 ? AircraftLabel(a) : AircraftLabel(a) + "-" + AircraftLabel(b);
}

/// One event of a run as the record schema holds it (names from the run's world and shapes).
/// Inline: `wingman sim --json` writes its events through it without the Monte-Carlo library.
[[nodiscard]] inline EventRow EventRowOf(const World& world, const Metrics& m, const Event& e) {
  auto object_name = [&](bool zone, int i) { return ObjectName(world, zone, i); };
  EventRow row;
  row.kind = EventKindName(e.kind);
  row.who = WhoLabel(e.a, e.b);
  row.a = e.a;
  row.b = e.b;
  row.object = e.kind == EventKind::kFormationUnreached
                   ? m.formations[static_cast<std::size_t>(e.object)].shape
                   : object_name(e.kind == EventKind::kNoFlyEntry, e.object);
  row.start_s = e.start_s;
  row.duration_s = e.duration_s;
  row.worst = e.worst;
  row.worst_time_s = e.worst_time_s;
  row.final = e.final;
  row.north_m = e.where_ned_m.x();
  row.east_m = e.where_ned_m.y();
  row.down_m = e.where_ned_m.z();
  row.forward_m = e.where_leader_m.x();
  row.right_m = e.where_leader_m.y();
  row.below_m = e.where_leader_m.z();
  row.phase = PhaseName(e.phase);
  row.phase_object = object_name(e.phase_zone, e.phase_object);
  row.leader_inside = e.at_start.leader_inside;
  row.slot_inside = e.at_start.slot_inside;
  row.link_stale = e.at_start.link_stale;
  row.link_dropped = e.at_start.link_dropped;
  row.saturated = e.at_start.saturated;
  row.leader_turning = e.at_start.leader_turning;
  row.link_age_s = e.at_start.link_age_s;
  row.sensed_s = e.at_start.sensed_s;
  row.avoidable = e.at_start.avoidable;
  row.sensed_too_late = e.at_start.sensed_too_late;
  row.avoiding_s = e.at_start.avoiding_s;
  row.avoiding = e.at_start.avoiding;
  return row;
}

/// One aircraft's or pair's exposure as the record schema holds it. Inline, as EventRowOf.
[[nodiscard]] inline ExposureRow ExposureRowOf(const Exposure& e) {
  ExposureRow row;
  row.a = e.a;
  row.b = e.b;
  row.who = WhoLabel(e.a, e.b);
  row.flown_s = e.flown_s;
  for (int k = 0; k < kExposedCount; ++k) row.*kExposedSeconds[k] = e.held_s[k];
  return row;
}

/// Flattens a simulation result into the metric columns and the event, pair, clearance,
/// formation and exposure rows (names from `s`, the run's scenario).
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
