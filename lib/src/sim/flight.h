#pragma once
/// Private to wingman_core (lib/src/sim): one run in flight, which Simulate and SimulateBatch
/// fly (fly.cpp). Its stages are in flight.cpp, its events and exposure in flight_events.cpp,
/// its world metrics in flight_world.cpp. The four files are one translation unit (CMake's
/// unity group `flight`, lib/CMakeLists.txt) and everything here has internal linkage, so that
/// the driver's calls into a flight's stages inline as they did when the flight was one file.

#include <algorithm>
#include <array>
#include <bit>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <deque>
#include <functional>
#include <iomanip>
#include <limits>
#include <memory>
#include <optional>
#include <span>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include "lanes/aircraft_stage.h"
#include "lanes/guidance_stage.h"
#include "lanes/near_stage.h"
#include "sim/frames.h"
#include "wingman/leader.h"
#include "wingman/random.h"
#include "wingman/sim.h"

namespace wingman {
namespace {  // one translation unit with fly.cpp (lib/CMakeLists.txt: UNITY_GROUP flight)

struct Craft {
  // What every step reads or writes first, together (a few cache lines a step).
  FollowerMode mode{FollowerMode::kFormation};
  double slot_error_m{std::numeric_limits<double>::quiet_NaN()};
  double sq_error_sum{0};
  long error_samples{0};
  long saturated_steps{0};
  double last_saturated_s{-std::numeric_limits<double>::infinity()};
  ApfCommand apf;  ///< held between APF ticks
  Vec3 gust_ned_mps{Vec3::Zero()};
  AutopilotTargets targets;
  // Then what the aircraft stage holds between steps, the link's and the PID law's.
  AircraftLoop loop;  ///< state, its flight condition, autopilot and inner-loop memory, controls
  FormationPidMemory formation;
  ApfControlMemory apf_control;
  double stalled_s{0};
  double data_time_s{0};     ///< when the data of the follower's command were sampled
  bool dropped{false};       ///< its latest link message was lost
  Kinematics leader_packet;  ///< PID law on a link: the leader's state as last received
  // While the ordered shape is yet to be reached: since when the follower is within the
  // tolerance of its slot (NaN: not now), and its largest slot error since the order.
  double in_slot_since_s{std::numeric_limits<double>::quiet_NaN()};
  double window_worst_m{-std::numeric_limits<double>::infinity()};
  double window_worst_s{0};
  double window_avoiding_s{0};  ///< of the window so far (EventCircumstances::avoiding_s)
};

/// Events while they last, one slot each: whether it is on, apart (what every step tests),
/// and the event.
struct OpenEvents {
  std::vector<char> on;
  std::vector<Event> e;
  void Grow(std::size_t k) {
    on.resize(on.size() + k, 0);
    e.resize(e.size() + k);
  }
};

/// One standard normal vector from each of `out`'s entries' draws from `r` (the third
/// component 0 without `vertical`). Each is drawn third, second, first component: the order in
/// which the GCC build has always drawn them (it evaluates a call's arguments right to left),
/// written out so that every compiler draws the same bits. `box_muller` does the pairs'
/// transcendental part (RandomStream::Normals: the bits of one Normal() at a time).
template <class Out>
void DrawNormals(RandomStream* r, bool vertical, RandomStream::BoxMuller box_muller,
                 std::vector<double>* draws, Out&& out, int count) {
  const int per = vertical ? 3 : 2;
  draws->resize(static_cast<std::size_t>(per) * count);
  r->Normals(draws->data(), per * count, box_muller);
  for (int i = 0; i < count; ++i) {
    const double* d = draws->data() + per * i;
    out(i, vertical ? Vec3(d[2], d[1], d[0]) : Vec3(d[1], d[0], 0.0));
  }
}

inline bool Finite(const AircraftState& x) {
  return x.lon.allFinite() && x.lat.allFinite() && x.pos_ned_m.allFinite();
}

/// What a flight reads and never writes (the model, as against the parts below that a step
/// writes): its scenario's figures and its options' budgets, derived once when it is made.
struct FlightModel {
  FlightModel(const ScenarioSpec& s, const SimOptions& opt, int batch);
  int aircraft;  ///< the leader and its followers
  double dt;
  long steps;
  // The leader's pilot (track and route modes); heading mode leaves the targets to the schedule.
  bool guided;
  bool attitude_frame;  ///< AttitudeFrame
  // The link that carries the shared data: the APF's ticks, or, when a link effect is set, the
  // same link (rate, noise, latency, dropouts) carrying the leader's state to the PID law.
  bool pid_link;
  FormationLaw law;
  int zones;
  std::size_t pairs;
  long apf_every;   ///< steps between APF ticks (0: no APF)
  long link_every;  ///< steps between link ticks (0: no link)
  // Exposure is sampled at every link tick (without a link, at the law's rate).
  long exposure_every;
  long gust_every;  ///< steps between gust draws (0: no turbulence)
  long latency_ticks;
  double link_period_s;
  double separation_limit_m, formation_tolerance_m, formation_hold_s;
  // The options a step reads: when the probe ends the run (+inf: no probe), the budgets.
  double probe_from_s;
  long max_steps;
  bool wall_budget;
  Vec2 route_start_ne_m;
  Vec2 known_wind_ne_mps;
  // The gusts' Gauss-Markov step: the decay over a draw's period and the innovation's sd.
  double gust_decay, gust_sd;
  int batch_size;  ///< runs flown side by side with it (its wall-clock budget is its own times
                   ///< that)
  std::chrono::steady_clock::time_point deadline;
};

/// The step at hand and its flags: what every step reads and writes, on its own cache line.
struct alignas(64) StepState {
  long step = 0;
  double t = 0;
  bool tracing = false, advance = false, all_in_slot = false, any_sat = false;
  bool drift_due = true;   ///< the lanes' drift is to be set at this step (the gusts changed)
  bool near_ran = false;   ///< the world stage ran this step's checks (NearComputed)
  int left_envelope = -1;  ///< the first aircraft whose new state is outside the envelope
  // As ApplyDueEntries last left them: the next schedule entry's time and the pending
  // command's (+inf for none), so that a step with nothing due reads neither.
  double entry_due_s = -std::numeric_limits<double>::infinity();
  double pending_due_s = -std::numeric_limits<double>::infinity();
};

/// The run's tallies and peaks so far, and whether the shape ordered last is yet to be reached,
/// as in its metrics (which change only at a new peak or when the shape is reached).
struct Peaks {
  long recorded = 0;  ///< instants whose metrics were recorded
  double last_recorded_s = 0;
  double saturated_steps = 0;            ///< steps with any aircraft saturated
  double bank_rad = 0, load_factor = 0;  ///< the metrics' initial ones (the flight's constructor)
  bool reach_open = true;
};

/// The link's state between ticks: the shared data in flight, its noise and dropout streams,
/// and a tick's storage, kept from tick to tick.
struct Link {
  explicit Link(const ScenarioSpec& s)
      : noise{s.random_seed, s.random_run, kStreamPositionNoise},
        dropout{s.random_seed, s.random_run, kStreamDropout} {}
  RandomStream noise, dropout;
  std::vector<double> draws;  ///< a tick's normal draws (capacity kept)
  std::deque<std::vector<Kinematics>> in_flight;
  Field tick_field;                  ///< a tick's follower field (FieldInto)
  std::vector<Kinematics> reckoned;  ///< latency compensation: the shared data dead-reckoned
  std::vector<Threat> threats;       ///< predictive avoidance: a follower's threats
  VelocityScratch avoid_scratch;     ///< ... and its solver's storage
};

/// Events while they last and what decides them: per pair (collision, separation) and per
/// aircraft and object. Objects are numbered zones first, then obstacles, and stored
/// object-major (q * n + i), so that an obstacle joining the world mid-run appends its rows.
struct EventBook {
  EventBook(std::size_t obstacles, int aircraft, std::size_t pairs)
      : touched(obstacles * aircraft, 0),
        pair_unchanged_sq(pairs, std::numeric_limits<double>::infinity()) {}
  OpenEvents collision, separation, object;
  std::vector<char> touched;  ///< [obstacle * n + i]: an obstacle contact of aircraft i
  std::vector<AircraftClearance> clearance;  ///< [q * n + i]
  // Each pair's and clearance's UnchangedBeyondSq, as its metrics and events were last left.
  std::vector<double> pair_unchanged_sq, object_unchanged_sq;
  // Each APF follower's first detection of each obstacle (follower-major, obstacles as
  // indexed): when (NaN: not yet) and whether the box could then have avoided it.
  std::vector<double> first_sensed_s;
  std::vector<char> avoidable_when_sensed;
  int objects = 0;
  bool world_grew = false;  ///< an obstacle joined the world since the last GrowObjects
};

/// Exposure (Metrics::exposure), per unit (every aircraft, then every pair): the flags of the
/// last sample (bit k: Exposed k), the step since which it holds them, and in steps the time
/// each flag was held before. A unit's flags change at few samples: only a change adds.
struct ExposureBook {
  explicit ExposureBook(std::size_t units) : flags(units, 0), since(units, 0), steps(units) {}
  std::vector<std::uint16_t> flags;
  std::vector<long> since;
  std::vector<std::array<long, kExposedCount>> steps;
  long next_sample_step = 0;
};

/// One run in flight (`Simulate`): what the run carries from step to step, and the stages of
/// a step in their order (docs/ARCHITECTURE.md, "Rules" 2). Each stage reads what the ones
/// before it wrote at this step: the entries due at t; sensing (every aircraft's kinematics,
/// the leader's data and frame, its pilot); the link tick (shared data, fields, solves, the
/// stall watch); at a link tick, the exposure sample; the gusts; the budget; guidance (every
/// aircraft's targets); the aircraft stage (control and dynamics, in SIMD lanes); the world metrics
/// and events at t (on the positions at t, which nothing since sensing has changed); the aircraft
/// metrics; the envelope.
class Flight {
 public:
  /// `batch`: the number of runs flown side by side with it (its wall-clock budget is its own
  /// times that).
  Flight(const ScenarioSpec& spec, const SimOptions& options, const TraceSink& sink,
         const CommandSource& source, int batch = 1);
  Flight(const Flight&) = delete;
  Flight& operator=(const Flight&) = delete;
  // The step at hand, in parts around the two lane stages (the leader's pilot; the aircraft
  // with the APF followers' formation control), which the driver (Fly) shares between the
  // flights it flies side by side.
  /// Starts the step: t, the entries due, sensing; a guided leader's pilot lane into `pilots`.
  void Start(std::vector<PilotLane>* pilots);
  /// Probe, link tick, gusts, budget; false when the run ends here (a probe, a stall, the
  /// budget), before any world metric of the step.
  bool BeforeGuidance();
  /// Guidance: the step's flags, every aircraft's targets or (APF followers in formation) its
  /// formation control's inputs, and its lane's inputs.
  void Guidance();
  /// After the aircraft stage; false when the run ends at this step.
  bool AfterAircraft();
  /// The run's result, once BeforeGuidance or AfterAircraft has returned false.
  RunResult Finish();
  [[nodiscard]] const ScenarioSpec& spec() const { return scenario; }
  [[nodiscard]] bool advance() const { return now.advance; }
  [[nodiscard]] double time() const { return now.t; }
  /// Whether this step is traced (the aircraft stage then writes back all it computed).
  [[nodiscard]] bool tracing_step() const { return now.tracing; }
  /// This flight's aircraft in the aircraft stage's lanes, aircraft i at lanes[i] (its own,
  /// until a driver moves them).
  std::vector<AircraftLane*> lanes;
  /// The normal draws' transcendental part (the driver's SIMD path; the same bits on each).
  RandomStream::BoxMuller box_muller = RandomStream::BoxMullerScalar;
  /// The world metrics' stage: `stage` flies this run's checks in lane `l` (their state goes
  /// there now), or with a null `stage` none does. SyncNear takes the state back.
  void BindNear(NearStage* stage, int l);
  void SyncNear();
  /// After the stage ran this step's checks: the world metrics look at its checks to look at.
  void NearComputed() { now.near_ran = near != nullptr; }
  /// The pairs (a, b) of aircraft whose separation the run watches, in its order.
  [[nodiscard]] std::vector<std::pair<int, int>> Pairs() const;
  [[nodiscard]] int zones() const { return model.zones; }
  [[nodiscard]] int aircraft() const { return model.aircraft; }

 private:
  // The stages of a step.
  void ApplyDueEntries();
  void Sense(std::vector<PilotLane>* pilots);
  bool Probe();     ///< the field probe: true when it ends the run
  bool LinkTick();  ///< false when a stall ends the run
  // Its parts: the shared data of this tick (the instant the followers see, and when it was),
  // the PID law's leader packet, and an APF follower's field, solve, avoidance and stall watch.
  const std::vector<Kinematics>& ShareData(double* seen_time_s);
  void PidPacket(const std::vector<Kinematics>& seen, double seen_time_s, int i);
  void ApfTick(const std::vector<Kinematics>& seen, double seen_time_s, int i,
               std::optional<InstantFrame>* frame);
  void StallWatch(const std::vector<Kinematics>& seen, int i);
  /// Predictive avoidance (apf.predictive_avoidance) on follower i's APF command, from the
  /// link tick's shared data `seen` and the world at t.
  /// True when it changed the command.
  bool Avoid(const std::vector<Kinematics>& seen, int i);
  void Detect(int i);
  void Gusts();
  bool OverBudget();  ///< true when the step or wall-clock budget ends the run
  void WorldMetrics();
  // Its parts: the pairs', the zones' (true when a follower is inside one) and the obstacles'
  // checks, each on the stage's marks `look` when one ran them; a check to look at.
  void PairMetrics(std::uint64_t look);
  bool ZoneMetrics(std::uint64_t look, bool interval);
  void ObstacleMetrics(bool interval);
  void AttendPair(std::size_t q, double least, double* unchanged_sq);
  bool AttendZone(int z, int i, double c, double least, double* unchanged_sq);
  void AircraftMetrics();
  void EnvelopeExit();
  // Entries and events.
  void Apply(const ScheduleEntry& e, bool scheduled);
  /// Keeps a finished event (Metrics::events) and tells the observer.
  void Record(const Event& e);
  void GrowObjects();
  void CloseEvent(OpenEvents* o, std::size_t slot, double t_end);
  void Place(Event* ev, const Vec3& where) const;
  Event StartEvent(EventKind k, int a, int b, int object, double t0,
                   const std::vector<Kinematics>& state) const;
  // The rules of an event's phase and circumstances (StartEvent), which the exposure shares.
  /// Follower f's deepest signed distance inside an obstacle's or zone's repulsive radius at
  /// `pos` (its position in the event's state): < 0 when that object's repulsion acts on it
  /// (`*object`: its index, zones first), else 0 (`*object` -1). 0 unless f flies in formation.
  double WithinRepulsion(int f, const Vec3& pos, int* object) const;
  [[nodiscard]] bool LeaderTurning(const std::vector<Kinematics>& state) const;
  /// The phase of the flight at t but avoidance (which is an event's followers' own).
  [[nodiscard]] Phase FlightPhase(bool turning) const;
  [[nodiscard]] bool InsideAnyZone(const Vec3& pos) const;
  /// Exposure: the flags every aircraft and pair has at t (the link tick's state), held from
  /// now. Expose sets unit u's; HoldExposure adds the flags u held since they were set to
  /// their times, up to step `until`.
  void SampleExposure();
  void Expose(std::size_t u, std::uint16_t flags);
  void HoldExposure(std::size_t u, long until);
  void Track(OpenEvents* o, std::size_t slot, bool active, double value, const Vec3& where,
             EventKind k, int a, int b, int object);
  void CloseFormationWindow();
  void ExchangeNear(bool in);  // the checks' state into the stage's rows, or back

  const SimOptions& opt;
  const TraceSink& trace;
  const CommandSource& commands;
  // Obstacles dropped by schedule entries or commands join the world as the run goes: the
  // run flies its own copy of the scenario (one copy per run, nothing per step).
  ScenarioSpec scenario;
  const AirframeParams& airframe = scenario.airframe;
  const Disturbances& dist = scenario.disturbances;
  const LeaderGuidance& guidance = scenario.leader_guidance;
  const FlightModel model;
  // What every step reads or writes of the flight itself, then what only a link tick, an event
  // or the run's end touches: a pass over eight flights then touches few lines of each.
  StepState now;
  Metrics& metrics = result.metrics;
  // The world stage this run flies in (BindNear) and its lane there. While bound, the checks'
  // state is the stage's.
  NearStage* near = nullptr;
  int near_lane = 0;
  Peaks peaks;
  std::vector<Craft> crafts = std::vector<Craft>(model.aircraft);
  // Every aircraft's kinematics at the step at hand, and at the next, which the aircraft stage
  // writes (AircraftLane::kinematics) and sensing takes.
  std::vector<Kinematics> kinematics = std::vector<Kinematics>(model.aircraft);
  std::vector<Kinematics> kinematics_next = std::vector<Kinematics>(model.aircraft);
  /// The leader's, at the step at hand.
  [[nodiscard]] const Kinematics& leader_kinematics() const { return kinematics[0]; }
  std::vector<AircraftStepMetrics> step_metrics = std::vector<AircraftStepMetrics>(model.aircraft);
  FormationShape shape = scenario.initial_shape;
  std::optional<double> in_slot_since;
  double pilot_bank_rad = 0;
  LeaderData leader;
  Eigen::Matrix3d leader_rotation;
  double leader_frame[6] = {0, 1, 0, 1, 0, 1};  // SetLeaderRotationFrom's, at the next step
  LeaderPilotMemory pilot;
  // ---- The rest.
  RunResult result;
  AutopilotGains leader_autopilot = scenario.autopilot;
  std::size_t next_entry = 0;
  std::optional<ScheduleEntry> pending;
  bool source_done = !commands;
  AutopilotGains formation_autopilot = scenario.autopilot;
  Link link{scenario};
  RandomStream wind{scenario.random_seed, scenario.random_run, kStreamWind};
  EventBook book{scenario.world.obstacles.size(), model.aircraft, model.pairs};
  ExposureBook exposure{static_cast<std::size_t>(model.aircraft) + model.pairs};
  std::vector<TraceSample> samples = std::vector<TraceSample>(trace ? model.aircraft : 0);
  std::vector<AircraftLane> own_lanes = std::vector<AircraftLane>(model.aircraft);
};

}  // namespace
}  // namespace wingman
