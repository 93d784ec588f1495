#pragma once
/// What a run gives: its metrics, its events (kind, who, when, phase, circumstances), the
/// exposure to each circumstance, the formations reached, its status (Simulate, RunResult).

#include <array>
#include <limits>
#include <optional>
#include <string>
#include <vector>

#include "wingman/scenario.h"

namespace wingman {

struct PairSeparation {
  int a{0}, b{0};  ///< aircraft indices: 0 leader, k follower Fk
  double min_m{0};
  double time_s{0};
};

/// Time to reach one commanded formation: every follower within tolerance of its slot and
/// staying there for the hold time; empty when not reached before the next change or the end.
struct FormationReach {
  std::string shape;
  double commanded_s{0};
  std::optional<double> reached_after_s;
  /// Slot assignment (apf.slot_assignment): follower k flies slot assignment[k - 1] of the
  /// shape's list (0-based). Empty when follower k flies slot k (the paper's law).
  std::vector<int> assignment;
};

/// The least clearance to one obstacle or no-fly zone over the followers (the manned leader
/// flies its schedule and avoids nothing).
struct ObjectClearance {
  int aircraft{0};
  double min_m{std::numeric_limits<double>::infinity()};  ///< to the surface; < 0 inside
  double time_s{0};
};

/// What happened: one episode of one class, from its first step to its last.
enum class EventKind {
  kCollision,        ///< a pair closer than `metrics.collision_distance_m`
  kSeparation,       ///< a pair closer than `metrics.separation_distance_m`
  kNoFlyEntry,       ///< an aircraft inside a no-fly zone
  kObstacleContact,  ///< an aircraft inside an obstacle's sphere
  kStall,            ///< a follower stalled in a local minimum (ends the run)
  kEnvelopeExit,     ///< an aircraft left the envelope (ends the run)
  kNonFinite,        ///< an aircraft's state became non-finite (ends the run)
  /// A follower that had not held its slot for the hold time when a shape's window closed (the
  /// next shape ordered, or the run's end): one per such follower and shape ordered after t = 0.
  kFormationUnreached,
};
inline constexpr int kEventKindCount = 8;
/// collision, separation, nfz_entry, obstacle_contact, stall, envelope_exit, non_finite,
/// formation_unreached.
[[nodiscard]] const char* EventKindName(EventKind k);

/// The phase of the flight an event started in, first match in this order (docs/MONTECARLO.md).
enum class Phase {
  kAvoidance,    ///< a follower of the event within the repulsive radius of an obstacle or zone
  kShapeChange,  ///< a shape was ordered after t = 0 and its formation is not reached yet
  kJoinUp,       ///< the initial formation is not reached yet
  kLeaderTurn,   ///< the leader's heading is more than 2 deg from its target or banked > 5 deg
  kSteady,       ///< none of these
};
inline constexpr int kPhaseCount = 5;
/// avoidance, shape_change, join_up, leader_turn, steady.
[[nodiscard]] const char* PhaseName(Phase p);

/// The circumstances of an event at its first step, derived from the state and the link.
struct EventCircumstances {
  bool leader_inside{false};   ///< the leader inside the event's zone (any zone for other kinds)
  bool slot_inside{false};     ///< a follower's slot of the event inside it (same rule)
  bool link_stale{false};      ///< a follower's command was built from data a tick old or older
  bool link_dropped{false};    ///< a follower holds its command: its latest message was lost
  bool saturated{false};       ///< an aircraft of the event had an actuator clipped in the last 1 s
  bool leader_turning{false};  ///< the leader turning (the leader_turn test), whatever the phase
  double link_age_s{0};        ///< the age of that data (the largest of the event's followers)
  /// An APF follower's obstacle contact: when it first sensed the obstacle (its surface within
  /// the sensing range, the grid's half extent when the scenario sets none; NaN: not before
  /// the contact), and whether one constant velocity within its eq 23 caps would then have
  /// kept it out (AvoidableByTheBox, over the predictive variant's horizon, else ever): the
  /// law failed when it would have, the obstacle was sensed too late when it would not.
  double sensed_s{std::numeric_limits<double>::quiet_NaN()};
  bool avoidable{false};
  bool sensed_too_late{false};
  /// A formation_unreached event: the time within its shape's window during which its
  /// follower was avoiding (within an obstacle's or zone's repulsive radius, or its command
  /// changed by predictive avoidance), sampled at its APF ticks (those whose message it received);
  /// NaN for the other kinds.
  /// `avoiding`: that time is not 0 (the window's circumstance, where the others are its
  /// last step's).
  double avoiding_s{std::numeric_limits<double>::quiet_NaN()};
  bool avoiding{false};
};

/// What an exposure counts (docs/MONTECARLO.md, "Exposure"): the circumstances of
/// EventCircumstances (not the obstacle-contact ones), then the phases in Phase's order.
enum class Exposed {
  kLeaderInside,   ///< the leader inside any no-fly zone
  kSlotInside,     ///< a follower's slot inside any no-fly zone
  kLinkStale,      ///< a follower's command built from data a tick old or older
  kLinkDropped,    ///< a follower's latest link message lost
  kSaturated,      ///< an actuator of an aircraft clipped in the last 1 s
  kLeaderTurning,  ///< the leader turning (the leader_turn test), whatever the phase
  kAvoidance,      ///< phase avoidance (any obstacle or zone)
  kShapeChange,    ///< phase shape_change
  kJoinUp,         ///< phase join_up
  kLeaderTurn,     ///< phase leader_turn
  kSteady,         ///< phase steady
};
inline constexpr int kExposedCount = 11;
/// leader_inside, slot_inside, link_stale, link_dropped, saturated, leader_turning, then the
/// phases' names (PhaseName).
[[nodiscard]] const char* ExposedName(Exposed k);
/// Whether `k` is a phase (exactly one phase holds at a time).
[[nodiscard]] constexpr bool IsPhase(Exposed k) { return k >= Exposed::kAvoidance; }

/// The flight time of one aircraft or one pair during which each circumstance and phase held
/// as an event of that aircraft (of that pair) starting then would have had them: the same
/// rules as EventCircumstances and Phase, any zone standing for the event's zone. Sampled at
/// every link tick (the law's rate; once per 1 / apf.rate_hz without a link) from the state
/// the tick sees, each sample held until the next one or the run's end: exact for the link's
/// circumstances, which change only at a tick, and to within a tick for the others.
struct Exposure {
  int a{0};           ///< the aircraft (0 leader, k follower Fk); a pair's first
  int b{-1};          ///< a pair's second, else -1
  double flown_s{0};  ///< the time sampled: the run's flight time
  std::array<double, kExposedCount> held_s{};  ///< by Exposed, s
};

/// An event's place, phase and circumstances are those of its start; a formation_unreached
/// event's (which starts at its shape's order) are those of the window's last recorded step,
/// but for its time avoiding, which is the window's (EventCircumstances::avoiding_s).
struct Event {
  EventKind kind{EventKind::kCollision};
  int a{0};   ///< the aircraft (0 leader, k follower Fk); a pair's first
  int b{-1};  ///< a pair's second, else -1
  /// The obstacle or no-fly zone index; formation_unreached: the shape's index in
  /// Metrics::formations; else -1.
  int object{-1};
  double start_s{0}, duration_s{0};
  /// Least distance (pairs, m), deepest penetration (m), the slot distance (stall), or the
  /// largest slot error over the shape's window (formation_unreached, m).
  double worst{0};
  double worst_time_s{0};
  /// formation_unreached: the slot error at the window's last step (NaN: not in formation);
  /// NaN for the other kinds.
  double final{std::numeric_limits<double>::quiet_NaN()};
  Vec3 where_ned_m{Vec3::Zero()};     ///< at the worst instant (formation_unreached: the last): the
                                      ///< aircraft (a pair's midpoint)
  Vec3 where_leader_m{Vec3::Zero()};  ///< the same in the leader frame (forward, right, down)
  Phase phase{Phase::kSteady};
  bool phase_zone{false};  ///< avoidance: of a no-fly zone, else of an obstacle
  int phase_object{-1};    ///< avoidance: its index among the zones or the obstacles
  EventCircumstances at_start;
};

/// One aircraft's clearance to one obstacle or zone over the run (the leader included).
struct AircraftClearance {
  int aircraft{0};
  bool zone{false};  ///< a no-fly zone, else an obstacle
  int object{0};
  double min_m{std::numeric_limits<double>::infinity()};  ///< to the surface; < 0 inside
  double time_s{0};
  double inside_s{0};
};

struct Metrics {
  std::vector<PairSeparation> pairs;  ///< every pair, (0,1), (0,2), ..., (N-1,N)
  PairSeparation min_separation;      ///< the closest pair
  int collisions{0};                  ///< pairs that came closer than the collision distance
  std::vector<FormationReach> formations;
  double rms_formation_error_m{0};  ///< all followers in formation mode, whole run
  std::vector<double> rms_formation_error_per_follower_m;
  double peak_bank_rad{0};
  int peak_bank_aircraft{0};
  double peak_bank_time_s{0};
  double peak_load_factor{1};
  int peak_load_factor_aircraft{0};
  double peak_load_factor_time_s{0};
  double saturation_fraction{0};  ///< fraction of steps with any actuator of any aircraft clipped
  std::vector<double> saturation_fraction_per_aircraft;
  std::vector<ObjectClearance> obstacle_clearance;  ///< one per obstacle
  std::vector<ObjectClearance> no_fly_clearance;    ///< one per no-fly zone
  int obstacle_collisions{0};      ///< (aircraft, obstacle) pairs that touched the sphere
  double no_fly_time_inside_s{0};  ///< time with any aircraft inside any no-fly zone
  ObjectClearance no_fly_deepest;  ///< the deepest incursion (min_m = -depth), if any
  std::vector<Event> events;       ///< in the order they ended (those open at the end last)
  std::vector<AircraftClearance> clearances;  ///< aircraft-major, obstacles then zones
  /// Every aircraft (the leader first), then every pair in the order of `pairs`.
  std::vector<Exposure> exposure;
};

/// "leader" for aircraft 0, "F<k>" for follower k.
[[nodiscard]] std::string AircraftLabel(int i);

enum class RunStatus { kOk, kNonFinite, kEnvelope, kStalled, kStepBudget, kTimeout };
[[nodiscard]] const char* RunStatusName(RunStatus s);

struct RunResult {
  RunStatus status{RunStatus::kOk};
  std::string message;
  double end_time_s{0};
  long steps{0};
  Metrics metrics;
};

}  // namespace wingman
