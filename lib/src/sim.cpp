#include "wingman/sim.h"

#include "aircraft_stage.h"
#include "guidance_stage.h"

#include "wingman/leader.h"
#include "wingman/random.h"
#include "wingman/simd.h"

#include <array>
#include <bit>
#include <charconv>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <deque>
#include <functional>
#include <iomanip>
#include <limits>
#include <sstream>

namespace wingman {

std::string AircraftLabel(int i) { return i == 0 ? "leader" : "F" + std::to_string(i); }

const char* RunStatusName(RunStatus s) {
  switch (s) {
    case RunStatus::kOk:
      return "ok";
    case RunStatus::kNonFinite:
      return "non_finite";
    case RunStatus::kEnvelope:
      return "envelope";
    case RunStatus::kStalled:
      return "stalled";
    case RunStatus::kStepBudget:
      return "step_budget";
    case RunStatus::kTimeout:
      return "timeout";
  }
  return "unknown";
}

const char* EventKindName(EventKind k) {
  switch (k) {
    case EventKind::kCollision:
      return "collision";
    case EventKind::kSeparation:
      return "separation";
    case EventKind::kNoFlyEntry:
      return "nfz_entry";
    case EventKind::kObstacleContact:
      return "obstacle_contact";
    case EventKind::kStall:
      return "stall";
    case EventKind::kEnvelopeExit:
      return "envelope_exit";
    case EventKind::kNonFinite:
      return "non_finite";
    case EventKind::kFormationUnreached:
      return "formation_unreached";
  }
  return "unknown";
}

const char* PhaseName(Phase p) {
  switch (p) {
    case Phase::kAvoidance:
      return "avoidance";
    case Phase::kShapeChange:
      return "shape_change";
    case Phase::kJoinUp:
      return "join_up";
    case Phase::kLeaderTurn:
      return "leader_turn";
    case Phase::kSteady:
      return "steady";
  }
  return "unknown";
}

const char* ExposedName(Exposed k) {
  switch (k) {
    case Exposed::kLeaderInside:
      return "leader_inside";
    case Exposed::kSlotInside:
      return "slot_inside";
    case Exposed::kLinkStale:
      return "link_stale";
    case Exposed::kLinkDropped:
      return "link_dropped";
    case Exposed::kSaturated:
      return "saturated";
    case Exposed::kLeaderTurning:
      return "leader_turning";
    case Exposed::kAvoidance:
      return PhaseName(Phase::kAvoidance);
    case Exposed::kShapeChange:
      return PhaseName(Phase::kShapeChange);
    case Exposed::kJoinUp:
      return PhaseName(Phase::kJoinUp);
    case Exposed::kLeaderTurn:
      return PhaseName(Phase::kLeaderTurn);
    case Exposed::kSteady:
      return PhaseName(Phase::kSteady);
  }
  return "unknown";
}

PreparedPlant Prepare(const ScenarioSpec& s) {
  CheckArithmetic();
  return {DesignInnerLoops(s.airframe, s.weights), Discretise(s.airframe, s.dt_s)};
}

namespace {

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

std::string Label(int i) { return AircraftLabel(i); }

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

bool Finite(const AircraftState& x) {
  return x.lon.allFinite() && x.lat.allFinite() && x.pos_ned_m.allFinite();
}

}  // namespace

namespace {
Kinematics KinematicsFrom(const AircraftState& x, const FlightCondition& f) {
  return {x.pos_ned_m, f.vel_ned_mps, f.speed_mps, f.psi_rad, f.theta_rad, f.phi_rad};
}
}  // namespace

Kinematics KinematicsOf(const AirframeParams& p, const AircraftState& x) {
  return KinematicsFrom(x, Condition(p, x));
}

Kinematics DeadReckoned(const Kinematics& k, double age_s, bool turning) {
  Kinematics out = k;
  const double omega = turning && k.speed_mps > 0 ? kG0 * math::Tan(k.phi_rad) / k.speed_mps : 0.0;
  if (omega == 0.0) {
    out.pos_ned_m = k.pos_ned_m + age_s * k.vel_ned_mps;
    return out;
  }
  // A coordinated turn at constant bank and speed: the heading and the horizontal velocity
  // turn at omega = g tan(phi) / V; the position follows the arc.
  const double a = omega * age_s, c = math::Cos(a), sn = math::Sin(a);
  const Vec3& v = k.vel_ned_mps;
  const Vec3 jv(-v.y(), v.x(), 0.0);  // v turned 90 deg to the right (positive omega)
  const Vec3 vh(v.x(), v.y(), 0.0);
  out.pos_ned_m =
      k.pos_ned_m + (sn / omega) * vh + ((1.0 - c) / omega) * jv + Vec3(0.0, 0.0, age_s * v.z());
  out.vel_ned_mps = c * vh + sn * jv + Vec3(0.0, 0.0, v.z());
  out.psi_rad = k.psi_rad + a;
  return out;
}

namespace {
/// Whether the APF's leader frame turns with the leader's attitude, not its heading alone.
bool AttitudeFrame(const ScenarioSpec& s) {
  return s.law == FormationLaw::kApf && !s.apf.planar && s.apf.body_frame;
}
}  // namespace

Eigen::Matrix3d ApfLeaderRotation(const ScenarioSpec& s, const Kinematics& l) {
  return LeaderRotation(l.psi_rad, l.theta_rad, l.phi_rad, AttitudeFrame(s));
}

namespace {
// Slots are (forward, right, up); the leader frame is (forward, right, down).
Vec3 SlotAt(const Kinematics& l, const Eigen::Matrix3d& leader_rotation, const Vec3& slot) {
  return l.pos_ned_m + leader_rotation * Vec3(slot.x(), slot.y(), -slot.z());
}
}  // namespace

Vec3 SlotPositionNed(const ScenarioSpec& s, const Kinematics& l, const Vec3& slot) {
  return SlotAt(l, ApfLeaderRotation(s, l), slot);
}

std::vector<int> AssignShapeSlots(const ScenarioSpec& s, const std::vector<Kinematics>& a,
                                  const FormationShape& shape) {
  const Kinematics& l = a[0];
  const Eigen::Matrix3d r = ApfLeaderRotation(s, l);
  std::vector<Vec3> from, to;
  for (std::size_t k = 0; k < shape.slots.size() && k + 1 < a.size(); ++k) {
    Vec3 x = r.transpose() * (a[k + 1].pos_ned_m - l.pos_ned_m);
    const Vec3& slot = shape.slots[k];
    Vec3 y(slot.x(), slot.y(), -slot.z());  // slots are (forward, right, up)
    if (s.apf.planar) x.z() = y.z() = 0.0;
    from.push_back(x);
    to.push_back(y);
  }
  return AssignSlots(from, to);
}

namespace {
/// What every follower's field of one instant shares (FieldInto): the leader frame's rotation
/// (ApfLeaderRotation) and the shape's least distance (MinFigureDist, eq 21).
struct InstantFrame {
  Eigen::Matrix3d rotation;
  double min_figure_dist_m;
};

InstantFrame FrameOf(const ScenarioSpec& s, const Kinematics& leader, const FormationShape& shape) {
  return {ApfLeaderRotation(s, leader), MinFigureDist(shape)};
}

/// BuildFollowerField into `*out`, whose repulsors' storage is reused, from the instant's
/// frame.
void FieldInto(const ScenarioSpec& s, const std::vector<Kinematics>& a, int follower, double t,
               const FormationShape& shape, const InstantFrame& frame, Field* out) {
  const ApfSpec& apf = s.apf;
  const Kinematics& l = a[0];
  const Kinematics& me = a[follower];
  Field& f = *out;
  f.repulsors.clear();
  f.planar = apf.planar;
  f.origin_ned_m = l.pos_ned_m;
  f.rotation = frame.rotation;
  f.goal_ned_m = SlotAt(l, frame.rotation, shape.slots[follower - 1]);
  f.k_a = apf.k_a;
  f.law = apf.law;
  f.firas_min_distance_m = apf.firas_min_distance_m;
  const double range = s.world.sensing_range_m;
  auto distance = [&](const Vec3& c) {
    Vec3 d = c - me.pos_ned_m;
    if (apf.planar) d.z() = 0.0;
    return d.norm();
  };
  // eqs 20-21: aircraft repulsive radii from the perceiving follower's speed and the shape.
  const double mfd = frame.min_figure_dist_m;
  const double r_leader = RepulsiveRadius(apf.radius, apf.radius.r_min_leader_m,
                                          RMax(apf.radius, true, mfd), me.speed_mps);
  const double r_follower = RepulsiveRadius(apf.radius, apf.radius.r_min_follower_m,
                                            RMax(apf.radius, false, mfd), me.speed_mps);
  for (std::size_t j = 0; j < a.size(); ++j) {
    if (static_cast<int>(j) == follower) continue;
    const bool is_leader = j == 0;
    const double r0 = is_leader ? r_leader : r_follower;
    if (distance(a[j].pos_ned_m) - r0 > range) continue;
    f.repulsors.push_back({is_leader ? RepulsorKind::kLeader : RepulsorKind::kFollower,
                           a[j].pos_ned_m, r0, is_leader ? apf.leader : apf.follower});
  }
  for (const Obstacle& o : s.world.obstacles) {
    const Vec3 c = CentreAt(o, t);
    // Law variant (off at 0): a moving obstacle's radius from its time to contact.
    const double r0 = apf.time_to_contact_s > 0
                          ? ClosingSpeedRadius(o.repulsive_radius_m, o.radius_m, c - me.pos_ned_m,
                                               o.velocity_ned_mps - me.vel_ned_mps,
                                               apf.time_to_contact_s, apf.planar)
                          : o.repulsive_radius_m;
    if (distance(c) - r0 > range) continue;
    f.repulsors.push_back({RepulsorKind::kObstacle, c, r0, apf.obstacle});
  }
  for (const NoFlyZone& z : s.world.no_fly_zones) {
    const Vec3 c(z.centre_ne_m.x(), z.centre_ne_m.y(), me.pos_ned_m.z());
    if ((c - me.pos_ned_m).head<2>().norm() - z.repulsive_radius_m > range) continue;
    f.repulsors.push_back(
        {RepulsorKind::kNoFlyZone, c, z.repulsive_radius_m, apf.no_fly, z.floor_m, z.ceiling_m});
  }
}
}  // namespace

Field BuildFollowerField(const ScenarioSpec& s, const std::vector<Kinematics>& a, int follower,
                         double t, const FormationShape& shape) {
  Field f;
  FieldInto(s, a, follower, t, shape, FrameOf(s, a[0], shape), &f);
  return f;
}

namespace {

/// Now plus `s` seconds, or the clock's end when that is past it (no budget overflows).
std::chrono::steady_clock::time_point DeadlineAfter(double s) {
  using Clock = std::chrono::steady_clock;
  const Clock::time_point now = Clock::now();
  if (!(s < std::chrono::duration<double>(Clock::time_point::max() - now).count())) {
    return Clock::time_point::max();
  }
  return now + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(s));
}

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
  bool Before();
  /// Guidance: the step's flags, every aircraft's targets or (APF followers in formation) its
  /// formation control's inputs, and its lane's inputs.
  void Guidance();
  /// After the aircraft stage; false when the run ends at this step.
  bool After();
  /// The run's result, once Before or After has returned false.
  RunResult Finish();
  [[nodiscard]] const ScenarioSpec& spec() const { return s; }
  [[nodiscard]] bool advance() const { return advance_; }
  [[nodiscard]] double time() const { return t; }
  /// Whether this step is traced (the aircraft stage then writes back all it computed).
  [[nodiscard]] bool tracing_step() const { return tracing; }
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
  void NearComputed() { near_ran = near != nullptr; }
  /// The pairs (a, b) of aircraft whose separation the run watches, in its order.
  [[nodiscard]] std::vector<std::pair<int, int>> Pairs() const;
  [[nodiscard]] int zones() const { return n_zones; }
  [[nodiscard]] int aircraft() const { return n; }

 private:
  // The stages of a step.
  void ApplyDueEntries();
  void Sense(std::vector<PilotLane>* pilots);
  bool Probe();     ///< the field probe: true when it ends the run
  bool LinkTick();  ///< false when a stall ends the run
  /// Predictive avoidance (apf.predictive_avoidance) on follower i's APF command, from the
  /// link tick's shared data `seen` and the world at t.
  void Avoid(const std::vector<Kinematics>& seen, int i);
  void Detect(int i);
  void Gusts();
  bool OverBudget();  ///< true when the step or wall-clock budget ends the run
  void WorldMetrics();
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

  const SimOptions& opt;
  const TraceSink& trace;
  const CommandSource& commands;
  // Obstacles dropped by schedule entries or commands join the world as the run goes: the
  // run flies its own copy of the scenario (one copy per run, nothing per step).
  ScenarioSpec grown;
  const ScenarioSpec& s = grown;
  const AirframeParams& p = s.airframe;
  // ---- What every step reads or writes of the flight itself, together, ahead of what only a
  // link tick, an event or the run's end touches (the scenario's figures a step reads are
  // copied here): a pass over eight flights then touches few lines of each.
  const int n = s.followers + 1;
  const double dt = s.dt_s;
  const long steps = std::lround(s.duration_s / dt);
  long step = 0;
  double t = 0;  // the step at hand
  const Disturbances& dist = s.disturbances;
  const LeaderGuidance& guidance = s.leader_guidance;
  Metrics& m = result.metrics;
  bool tracing = false, advance_ = false, all_in_slot = false, any_sat = false;
  bool drift_due = true;  // the lanes' drift is to be set at this step (the gusts changed)
  bool near_ran = false;  // the world stage ran this step's checks (NearComputed)
  // The leader's pilot (track and route modes); heading mode leaves the targets to the schedule.
  const bool guided = guidance.mode != LeaderGuidanceMode::kHeading;
  const bool attitude_frame = AttitudeFrame(s);
  // The link that carries the shared data: the APF's ticks, or, when a link effect is set, the
  // same link (rate, noise, latency, dropouts) carrying the leader's state to the PID law.
  const bool pid_link =
      s.law == FormationLaw::kPid &&
      (dist.position_noise_m > 0 || dist.latency_s > 0 || dist.dropout_probability > 0);
  const FormationLaw law = s.law;
  int left_envelope = -1;  // the first aircraft whose new state is outside the envelope
  // Events while they last: per pair (collision, separation) and per aircraft and object.
  // Objects are numbered zones first, then obstacles, and stored object-major (q * n + i), so
  // that an obstacle joining the world mid-run appends its rows.
  const int n_zones = static_cast<int>(s.world.no_fly_zones.size());
  int n_objects = 0;
  bool world_grew = false;  // an obstacle joined the world since the last GrowObjects
  const std::size_t n_pairs = static_cast<std::size_t>(n) * (n - 1) / 2;  // m.pairs.size()
  // The world stage this run flies in (BindNear) and its lane there. While bound, the checks'
  // state is the stage's.
  NearStage* near = nullptr;
  int near_lane = 0;
  const long apf_every =
      s.law == FormationLaw::kApf ? std::max(1L, std::lround(1.0 / (s.apf.rate_hz * dt))) : 0;
  const long link_every =
      pid_link ? std::max(1L, std::lround(1.0 / (s.apf.rate_hz * dt))) : apf_every;
  // Exposure is sampled at every link tick (without a link, at the law's rate).
  const long exposure_every = link_every > 0
                                  ? link_every
                                  : std::max(1L, std::lround(1.0 / (s.apf.rate_hz * dt)));
  long next_exposure_step = 0;
  const long gust_every = dist.turbulence_sd_mps > 0
                              ? std::max(1L, std::lround(1.0 / (dist.turbulence_rate_hz * dt)))
                              : 0;
  // As ApplyDueEntries last left them: the next schedule entry's time and the pending
  // command's (+inf for none), so that a step with nothing due reads neither.
  double entry_due_s = -std::numeric_limits<double>::infinity();
  double pending_due_s = -std::numeric_limits<double>::infinity();
  long recorded = 0;  // instants whose metrics were recorded
  double last_recorded_s = 0;
  double sat_steps_any = 0;
  // The run's peaks so far and whether the shape ordered last is yet to be reached, as in its
  // metrics (which change only at a new peak or when the shape is reached).
  double peak_bank_rad = 0, peak_load_factor = 0;  // the metrics' initial ones (constructor)
  bool reach_open = true;
  const double separation_limit_m = s.metrics.separation_distance_m;
  const double formation_tolerance_m = s.metrics.formation_tolerance_m;
  const double formation_hold_s = s.metrics.formation_hold_s;
  // The options a step reads: when the probe ends the run (+inf: no probe), the budgets.
  const double probe_from_s =
      opt.probe ? opt.probe->time_s - 1e-9 : std::numeric_limits<double>::infinity();
  const long max_steps = opt.max_steps;
  const bool wall_budget = opt.wall_budget_s > 0;
  std::vector<Craft> crafts = std::vector<Craft>(n);
  // Every aircraft's kinematics at the step at hand, and at the next, which the aircraft stage
  // writes (AircraftLane::kinematics) and sensing takes.
  std::vector<Kinematics> kinematics = std::vector<Kinematics>(n);
  std::vector<Kinematics> kinematics_next = std::vector<Kinematics>(n);
  /// The leader's, at the step at hand.
  const Kinematics& lk() const { return kinematics[0]; }
  std::vector<AircraftStepMetrics> step_metrics = std::vector<AircraftStepMetrics>(n);
  FormationShape shape = s.initial_shape;
  std::optional<double> in_slot_since;
  double pilot_bank_rad = 0;
  const Vec2 route_start_ne_m = s.leader.pos_ned_m.head<2>();
  const Vec2 known_wind_ne_mps = s.disturbances.wind_mean_ned_mps.head<2>();
  LeaderData leader;
  Eigen::Matrix3d leader_rotation;
  double leader_frame[6] = {0, 1, 0, 1, 0, 1};  // SetLeaderRotationFrom's, at the next step
  LeaderPilotMemory pilot;
  // ---- The rest.
  RunResult result;
  AutopilotGains leader_autopilot = s.autopilot;
  std::size_t next_entry = 0;
  std::optional<ScheduleEntry> pending;
  bool source_done = !commands;
  AutopilotGains formation_autopilot = s.autopilot;
  RandomStream noise{s.random_seed, s.random_run, kStreamPositionNoise};
  RandomStream dropout{s.random_seed, s.random_run, kStreamDropout};
  RandomStream wind{s.random_seed, s.random_run, kStreamWind};
  std::vector<double> draws;  // a tick's normal draws (capacity kept)
  const long latency_ticks = link_every > 0 ? std::lround(dist.latency_s / (link_every * dt)) : 0;
  std::deque<std::vector<Kinematics>> link;
  Field tick_field;  // a link tick's follower field (FieldInto), its storage kept tick to tick
  std::vector<Kinematics> reckoned;  // latency compensation: the shared data dead-reckoned
  // Each APF follower's first detection of each obstacle (follower-major, obstacles as
  // indexed): when (NaN: not yet) and whether the box could then have avoided it.
  std::vector<double> first_sensed_s;
  std::vector<char> avoidable_when_sensed;
  std::vector<Threat> threats;    // predictive avoidance: a follower's threats at a link tick
  VelocityScratch avoid_scratch;  // ... and its solver's storage, both kept tick to tick
  // The gusts' Gauss-Markov step: the decay over a draw's period and the innovation's sd.
  const double gust_decay = math::Exp(-gust_every * dt / dist.turbulence_time_s);
  const double gust_sd = dist.turbulence_sd_mps * std::sqrt(1.0 - gust_decay * gust_decay);
  const int batch_size;
  const std::chrono::steady_clock::time_point deadline;
  std::vector<char> touched = std::vector<char>(s.world.obstacles.size() * n, 0);
  OpenEvents open_collision, open_separation, open_object;
  std::vector<AircraftClearance> clearance;  // [q * n + i]
  // Each pair's and clearance's Beyond2, as its metrics and events were last left.
  std::vector<double> pair_beyond2, object_beyond2;
  void ExchangeNear(bool in);  // the checks' state into the stage's rows, or back
  const double link_period_s = link_every > 0 ? link_every* dt : 0.0;
  // Exposure (Metrics::exposure), per unit (every aircraft, then every pair): the flags of the
  // last sample (bit k: Exposed k), the step since which it holds them, and in steps the time
  // each flag was held before. A unit's flags change at few samples: only a change adds.
  std::vector<std::uint16_t> exposed = std::vector<std::uint16_t>(n + n_pairs, 0);
  std::vector<long> exposed_since = std::vector<long>(n + n_pairs, 0);
  std::vector<std::array<long, kExposedCount>> exposed_steps =
      std::vector<std::array<long, kExposedCount>>(n + n_pairs);
  std::vector<TraceSample> samples = std::vector<TraceSample>(trace ? n : 0);
  std::vector<AircraftLane> own_lanes = std::vector<AircraftLane>(n);
};

Flight::Flight(const ScenarioSpec& spec, const SimOptions& options, const TraceSink& sink,
               const CommandSource& source, int batch)
    : opt(options),
      trace(sink),
      commands(source),
      grown(spec),
      batch_size(batch),
      deadline(DeadlineAfter(opt.wall_budget_s * batch)) {
  auto init_craft = [&](Craft& c, const AircraftInit& init) {
    AircraftState& x = c.loop.x;
    x.pos_ned_m = init.pos_ned_m;
    x.lat[4] = init.heading_rad;
    x.lon[0] = init.speed_mps.value_or(p.trim.speed_mps) - p.trim.speed_mps;
    c.targets = HoldCurrent(p, x);
    c.loop.f = Condition(p, x);
    c.mode = s.follower_mode;
  };
  init_craft(crafts[0], s.leader);
  for (int k = 1; k < n; ++k) init_craft(crafts[k], s.follower_init[k - 1]);
  for (int a = 0; a < n; ++a) {
    for (int b = a + 1; b < n; ++b) {
      m.pairs.push_back({a, b, std::numeric_limits<double>::infinity(), 0.0});
    }
  }
  m.formations.push_back({shape.name, 0.0, std::nullopt, {}});
  peak_bank_rad = m.peak_bank_rad;
  peak_load_factor = m.peak_load_factor;
  pilot.course_rad = s.leader.heading_rad;
  if (guided && guidance.bank_rad > 0) {
    leader_autopilot.heading.out_min = -guidance.bank_rad;
    leader_autopilot.heading.out_max = guidance.bank_rad;
  }
  pilot_bank_rad = leader_autopilot.heading.out_max;
  formation_autopilot.heading.out_min = -s.formation_pid.bank_limit_rad;
  formation_autopilot.heading.out_max = s.formation_pid.bank_limit_rad;
  m.obstacle_clearance.resize(s.world.obstacles.size());
  m.no_fly_clearance.resize(s.world.no_fly_zones.size());
  pair_beyond2.assign(m.pairs.size(), std::numeric_limits<double>::infinity());
  open_collision.Grow(m.pairs.size());
  open_separation.Grow(m.pairs.size());
  GrowObjects();
  for (int i = 0; i < n; ++i) {
    own_lanes[i].loop = &crafts[i].loop;
    own_lanes[i].targets = &crafts[i].targets;
    own_lanes[i].metrics = &step_metrics[i];
    own_lanes[i].autopilot = &s.autopilot;
    own_lanes[i].formation_memory = &crafts[i].apf_control;
    own_lanes[i].load_floor = &m.peak_load_factor;  // then AircraftMetrics sets it
    // What sensing takes at step 0 (Sense: the ground velocity, no gust yet).
    const AircraftLoop& a = crafts[i].loop;
    kinematics_next[i] = KinematicsFrom(a.x, a.f);
    kinematics_next[i].vel_ned_mps =
        a.f.vel_ned_mps + (dist.wind_mean_ned_mps + crafts[i].gust_ned_mps);
    own_lanes[i].kinematics = &kinematics_next[i];
  }
  // The leader frame's sines and cosines at step 0; the aircraft stage takes them after.
  const Kinematics& l0 = kinematics_next[0];
  LeaderFrameSinCos(l0.psi_rad, l0.theta_rad, l0.phi_rad, AttitudeFrame(s), leader_frame);
  own_lanes[0].frame = leader_frame;
  own_lanes[0].frame_attitude = AttitudeFrame(s);
  for (AircraftLane& l : own_lanes) lanes.push_back(&l);
}

void Flight::Start(std::vector<PilotLane>* pilots) {
  t = step * dt;
  ApplyDueEntries();
  Sense(pilots);
}

bool Flight::Before() {
  if (Probe()) return false;
  if (!LinkTick()) return false;
  if (step == next_exposure_step) {
    SampleExposure();
    next_exposure_step += exposure_every;
  }
  Gusts();
  if (OverBudget()) return false;
  return true;
}

bool Flight::After() {
  WorldMetrics();
  AircraftMetrics();
  if (tracing) trace(t, samples);
  if (!advance_) return false;
  EnvelopeExit();
  ++step;
  return result.status == RunStatus::kOk;
}

// Schedule entries and run-time commands due at or before t.
void Flight::ApplyDueEntries() {
  // Nothing due: the loops below would apply nothing (the same tests, on the times they left).
  if (!(entry_due_s <= t + 1e-9) && pending_due_s > t + 1e-9) return;
  while (next_entry < s.schedule.size() && s.schedule[next_entry].time_s <= t + 1e-9) {
    Apply(s.schedule[next_entry++], true);
  }
  for (;;) {
    if (!pending && !source_done) {
      pending = commands();
      if (!pending) source_done = true;
    }
    if (!pending || pending->time_s > t + 1e-9) break;
    Apply(*pending, false);
    pending.reset();
  }
  // The loop ends with a command pending or the source done.
  constexpr double kNone = std::numeric_limits<double>::infinity();
  entry_due_s = next_entry < s.schedule.size() ? s.schedule[next_entry].time_s : kNone;
  pending_due_s = pending ? pending->time_s : kNone;
}

void Flight::Apply(const ScheduleEntry& e, bool scheduled) {
  if (opt.observer.applied) opt.observer.applied(t, e, scheduled);
  if (e.shape) CloseFormationWindow();  // before the entry changes the leader's targets
  if (e.manoeuvre) {
    for (int i = 0; i < n; ++i) {
      // The leader always, autonomous followers too: they fly the manoeuvre on their own.
      if (i == 0 || crafts[i].mode == FollowerMode::kAutonomous) {
        crafts[i].targets = ApplyCommand(p, crafts[i].loop.x, crafts[i].targets, *e.manoeuvre);
      }
    }
    const bool heading_mode = e.manoeuvre->mode == FlightMode::kHeadingConstantAltitude ||
                              e.manoeuvre->mode == FlightMode::kHeadingVariableAltitude;
    // Track mode: the ordered heading is a ground track (unwrapped, with the turn's direction).
    if (heading_mode) pilot.course_rad = crafts[0].targets.heading_rad;
  }
  if (e.follower_mode) {
    for (int i = 1; i < n; ++i) {
      if (crafts[i].mode != *e.follower_mode) {
        crafts[i].mode = *e.follower_mode;
        crafts[i].targets = HoldCurrent(p, crafts[i].loop.x);
        crafts[i].formation = {};
        crafts[i].apf_control = {};
        lanes[i]->ResetFormationMemory();  // the aircraft stage's copy
        crafts[i].apf = {};
      }
    }
  }
  if (e.shape) {
    for (int i = 1; i < n; ++i) {
      crafts[i].in_slot_since_s = std::numeric_limits<double>::quiet_NaN();
      crafts[i].window_worst_m = -std::numeric_limits<double>::infinity();
    }
    shape = *e.shape;
    m.formations.push_back({shape.name, t, std::nullopt, {}});
    reach_open = true;
    if (s.law == FormationLaw::kApf && s.apf.slot_assignment) {
      // Law variant: the followers take the new slots that minimise the total squared
      // travel from where they are now (state at t); the shape's list is reordered so that
      // slot k - 1 is follower k's, which every slot error, event and metric then uses.
      std::vector<Kinematics> now(n);
      for (int i = 0; i < n; ++i) now[i] = KinematicsFrom(crafts[i].loop.x, crafts[i].loop.f);
      const std::vector<int> slot_of = AssignShapeSlots(s, now, shape);
      FormationShape ordered = shape;
      for (int k = 0; k < s.followers; ++k) ordered.slots[k] = shape.slots[slot_of[k]];
      shape = std::move(ordered);
      m.formations.back().assignment = slot_of;
    }
    in_slot_since.reset();
  }
  if (e.obstacle) {
    grown.world.obstacles.push_back(*e.obstacle);
    world_grew = true;
  }
}

void Flight::GrowObjects() {
  const int now = n_zones + static_cast<int>(s.world.obstacles.size());
  for (int q = n_objects; q < now; ++q) {
    for (int i = 0; i < n; ++i) {
      AircraftClearance ac;
      ac.aircraft = i;
      ac.zone = q < n_zones;
      ac.object = ac.zone ? q : q - n_zones;
      clearance.push_back(ac);
      object_beyond2.push_back(std::numeric_limits<double>::infinity());
      open_object.Grow(1);
    }
  }
  n_objects = now;
}

void Flight::CloseEvent(OpenEvents* o, std::size_t slot, double t_end) {
  Event& e = o->e[slot];
  e.duration_s = t_end - e.start_s;
  if (e.kind == EventKind::kNoFlyEntry || e.kind == EventKind::kObstacleContact) {
    e.worst = -e.worst;  // tracked as the least clearance, reported as the depth
  }
  Record(e);
  o->on[slot] = 0;
}

void Flight::Record(const Event& e) {
  m.events.push_back(e);
  if (opt.observer.event) opt.observer.event(e, true);
}

// Every aircraft's kinematics at t (ground velocity; the aircraft stage wrote them at the step
// before), the leader's data and frame, its pilot.
void Flight::Sense(std::vector<PilotLane>* pilots) {
  // The stage wrote t's into kinematics_next; it writes t + dt's into the other buffer
  // (Guidance points the lanes at it).
  kinematics.swap(kinematics_next);
  leader = LeaderData{lk().pos_ned_m, lk().psi_rad, lk().speed_mps, -lk().vel_ned_mps.z(),
                      lk().vel_ned_mps};
  // Once for every slot (ApfLeaderRotation, into its place), from the sines and cosines the
  // aircraft stage took in the leader's lane.
  SetLeaderRotationFrom(leader_frame, attitude_frame, &leader_rotation);
  if (guided) {
    const LeaderView view{lk().pos_ned_m.head<2>(), lk().vel_ned_mps.head<2>(), lk().psi_rad,
                          lk().speed_mps};
    // Its heading target comes from the pilot stage, in lanes with the other runs' leaders.
    PilotLane& lane = pilots->emplace_back();
    lane.heading_rad = &crafts[0].targets.heading_rad;
    PilotInputOf(guidance, route_start_ne_m, pilot_bank_rad, known_wind_ne_mps, view, &pilot,
                 &lane.in);
  }
}

// An event's place, phase and circumstances, from the state at t (docs/MONTECARLO.md).
void Flight::Place(Event* ev, const Vec3& where) const {
  ev->where_ned_m = where;
  ev->where_leader_m = leader_rotation.transpose() * (where - lk().pos_ned_m);
}

// `state`: the kinematics whose positions and headings are the loops' state at the event (at t,
// or at t + dt for an event at the step's end).
Event Flight::StartEvent(EventKind k, int a, int b, int object, double t0,
                         const std::vector<Kinematics>& state) const {
  Event ev;
  ev.kind = k;
  ev.a = a;
  ev.b = b;
  ev.object = object;
  ev.start_s = t0;
  int followers_of[2];
  int nf = 0;
  if (a > 0) followers_of[nf++] = a;
  if (b > 0) followers_of[nf++] = b;
  if (s.law == FormationLaw::kApf) {
    // The first (follower, object) of the deepest, as one loop over both would find it.
    double deepest = 0.0;
    for (int j = 0; j < nf; ++j) {
      int q = -1;
      const double within = WithinRepulsion(followers_of[j], state[followers_of[j]].pos_ned_m, &q);
      if (within < deepest) {
        deepest = within;
        ev.phase = Phase::kAvoidance;
        ev.phase_zone = q < n_zones;
        ev.phase_object = ev.phase_zone ? q : q - n_zones;
      }
    }
  }
  const bool turning = LeaderTurning(state);
  ev.at_start.leader_turning = turning;
  if (ev.phase != Phase::kAvoidance) ev.phase = FlightPhase(turning);
  auto inside = [&](const Vec3& pos) {
    if (k == EventKind::kNoFlyEntry) return Clearance(s.world.no_fly_zones[object], pos) < 0;
    return InsideAnyZone(pos);
  };
  EventCircumstances& at = ev.at_start;
  at.leader_inside = inside(state[0].pos_ned_m);
  for (int j = 0; j < nf; ++j) {
    const int f = followers_of[j];
    const Craft& c = crafts[f];
    if (c.mode != FollowerMode::kFormation) continue;
    at.slot_inside = at.slot_inside || inside(SlotAt(lk(), leader_rotation, shape.slots[f - 1]));
    if (link_period_s > 0) {
      const double age = t - c.data_time_s;
      at.link_age_s = std::max(at.link_age_s, age);
      at.link_stale = at.link_stale || age >= link_period_s - 1e-9;
      at.link_dropped = at.link_dropped || c.dropped;
    }
  }
  for (int x : {a, b}) {
    if (x >= 0 && t - crafts[x].last_saturated_s <= 1.0 + 1e-9) at.saturated = true;
  }
  if (k == EventKind::kObstacleContact && a > 0 && s.law == FormationLaw::kApf) {
    const std::size_t obstacles = s.world.obstacles.size();
    const std::size_t at_k = static_cast<std::size_t>(a) * obstacles + object;
    const bool sensed = at_k < first_sensed_s.size() && !std::isnan(first_sensed_s[at_k]);
    at.sensed_s = sensed ? first_sensed_s[at_k] : std::numeric_limits<double>::quiet_NaN();
    at.avoidable = sensed && avoidable_when_sensed[at_k];
    at.sensed_too_late = !at.avoidable;
  }
  return ev;
}

double Flight::WithinRepulsion(int f, const Vec3& pos, int* object) const {
  *object = -1;
  double deepest = 0.0;
  if (crafts[f].mode != FollowerMode::kFormation) return deepest;
  const Kinematics& kin = kinematics[f];
  for (int q = 0; q < n_objects; ++q) {
    // Within the repulsive radius: the repulsion acts on the follower.
    double within;
    if (q >= n_zones) {
      const Obstacle& ob = s.world.obstacles[q - n_zones];
      // With the time-to-contact variant, that radius at the follower's state now.
      const double r0 = s.apf.time_to_contact_s > 0
                            ? ClosingSpeedRadius(ob.repulsive_radius_m, ob.radius_m,
                                                 CentreAt(ob, t) - kin.pos_ned_m,
                                                 ob.velocity_ned_mps - kin.vel_ned_mps,
                                                 s.apf.time_to_contact_s, s.apf.planar)
                            : ob.repulsive_radius_m;
      within = Clearance(ob, t, pos) - (r0 - ob.radius_m);
    } else {
      const NoFlyZone& z = s.world.no_fly_zones[q];
      within = Clearance(z, pos) - (z.repulsive_radius_m - z.radius_m);
    }
    if (within < deepest) {
      deepest = within;
      *object = q;
    }
  }
  return deepest;
}

bool Flight::LeaderTurning(const std::vector<Kinematics>& state) const {
  return std::abs(crafts[0].targets.heading_rad - state[0].psi_rad) > Deg(2) ||
         std::abs(lk().phi_rad) > Deg(5);
}

Phase Flight::FlightPhase(bool turning) const {
  const FormationReach& reach = m.formations.back();
  if (!reach.reached_after_s) return m.formations.size() > 1 ? Phase::kShapeChange : Phase::kJoinUp;
  return turning ? Phase::kLeaderTurn : Phase::kSteady;
}

bool Flight::InsideAnyZone(const Vec3& pos) const {
  for (const NoFlyZone& z : s.world.no_fly_zones) {
    if (Clearance(z, pos) < 0) return true;
  }
  return false;
}

namespace {
constexpr std::uint16_t Bit(Exposed k) {
  return static_cast<std::uint16_t>(1u << static_cast<int>(k));
}
constexpr std::uint16_t Bit(Phase p) {
  return static_cast<std::uint16_t>(
      1u << (static_cast<int>(Exposed::kAvoidance) + static_cast<int>(p)));
}
constexpr std::uint16_t kPhaseBits = Bit(Phase::kAvoidance) | Bit(Phase::kShapeChange) |
                                     Bit(Phase::kJoinUp) | Bit(Phase::kLeaderTurn) |
                                     Bit(Phase::kSteady);
}  // namespace

// Every aircraft's flags as an event of it alone starting at t would have them (StartEvent, from
// the same state: the link's as this tick left it), and every pair's as one of the pair's: either
// aircraft's circumstance, avoidance when either is in it, else the flight's phase.
void Flight::SampleExposure() {
  const bool turning = LeaderTurning(kinematics);
  std::uint16_t common = Bit(FlightPhase(turning));
  if (turning) common |= Bit(Exposed::kLeaderTurning);
  if (InsideAnyZone(kinematics[0].pos_ned_m)) common |= Bit(Exposed::kLeaderInside);
  for (int i = 0; i < n; ++i) {
    const Craft& c = crafts[i];
    std::uint16_t flags = common;
    if (t - c.last_saturated_s <= 1.0 + 1e-9) flags |= Bit(Exposed::kSaturated);
    if (i > 0 && c.mode == FollowerMode::kFormation) {
      int q = -1;
      if (s.law == FormationLaw::kApf && WithinRepulsion(i, kinematics[i].pos_ned_m, &q) < 0.0) {
        flags = static_cast<std::uint16_t>((flags & ~kPhaseBits) | Bit(Phase::kAvoidance));
      }
      if (n_zones > 0 && InsideAnyZone(SlotAt(lk(), leader_rotation, shape.slots[i - 1]))) {
        flags |= Bit(Exposed::kSlotInside);
      }
      if (link_period_s > 0) {
        if (t - c.data_time_s >= link_period_s - 1e-9) flags |= Bit(Exposed::kLinkStale);
        if (c.dropped) flags |= Bit(Exposed::kLinkDropped);
      }
    }
    Expose(i, flags);
  }
  for (std::size_t q = 0; q < n_pairs; ++q) {
    std::uint16_t flags = exposed[m.pairs[q].a] | exposed[m.pairs[q].b];
    if (flags & Bit(Phase::kAvoidance)) {
      flags = static_cast<std::uint16_t>((flags & ~kPhaseBits) | Bit(Phase::kAvoidance));
    }
    Expose(n + q, flags);
  }
}

void Flight::Expose(std::size_t u, std::uint16_t flags) {
  if (flags == exposed[u]) return;
  HoldExposure(u, step);
  exposed[u] = flags;
}

void Flight::HoldExposure(std::size_t u, long until) {
  const long held = until - exposed_since[u];
  for (unsigned b = exposed[u]; b != 0 && held > 0; b &= b - 1) {
    exposed_steps[u][std::countr_zero(b)] += held;
  }
  exposed_since[u] = until;
}

void Flight::Track(OpenEvents* o, std::size_t slot, bool active, double value, const Vec3& where,
                   EventKind k, int a, int b, int object) {
  Event& e = o->e[slot];
  if (active) {
    if (!o->on[slot]) {
      o->on[slot] = 1;
      e = StartEvent(k, a, b, object, t, kinematics);
      e.worst = std::numeric_limits<double>::infinity();
      if (opt.observer.event) opt.observer.event(e, false);
    }
    if (value < e.worst) {
      e.worst = value;
      e.worst_time_s = t;
      Place(&e, where);
    }
  } else if (o->on[slot]) {
    CloseEvent(o, slot, t);
  }
}

// A shape's window closes (the next shape ordered, or the run's end) at the last recorded
// step: each follower that had not held its slot for the hold time by then is an event, with
// its place, phase and circumstances at that step.
void Flight::CloseFormationWindow() {
  if (!reach_open || m.formations.size() < 2 || recorded == 0) return;
  const FormationReach& reach = m.formations.back();
  const double end_s = last_recorded_s;
  const double now_s = t;
  t = end_s;  // the step the state is of, for StartEvent's circumstances
  for (int i = 1; i < n; ++i) {
    const Craft& c = crafts[i];
    if (c.in_slot_since_s <= end_s - formation_hold_s + 1e-9) continue;  // held (NaN: not)
    Event e = StartEvent(EventKind::kFormationUnreached, i, -1,
                         static_cast<int>(m.formations.size()) - 1, reach.commanded_s, kinematics);
    e.duration_s = end_s - reach.commanded_s;
    e.worst = std::isfinite(c.window_worst_m) ? c.window_worst_m
                                              : std::numeric_limits<double>::quiet_NaN();
    e.worst_time_s = c.window_worst_s;
    e.final = c.slot_error_m;
    Place(&e, kinematics[i].pos_ned_m);
    Record(e);
  }
  t = now_s;
  reach_open = false;
}

bool Flight::Probe() {
  if (t >= probe_from_s) {
    const FieldProbe& pr = *opt.probe;
    const Field field = BuildFollowerField(s, kinematics, pr.follower, t, shape);
    const ApfCommand cmd =
        SolveApf(field, s.apf.grid, s.apf.solver, s.apf.velocity, kinematics[pr.follower].pos_ned_m,
                 kinematics[pr.follower].psi_rad);
    pr.sink(t, field, cmd, kinematics[pr.follower].pos_ned_m);
    return true;
  }
  return false;
}

bool Flight::LinkTick() {
  // Link tick; for the APF (Sect. VII.A) the leader builds every follower's field
  // from the shared data and the follower solves it.
  if (link_every > 0 && step % link_every == 0) {
    // The shared data: this tick's positions with link noise, delivered `latency`
    // ticks late.
    std::vector<Kinematics> shared;
    if (static_cast<long>(link.size()) > latency_ticks) {  // the oldest leaves: its storage
      shared = std::move(link.front());
      link.pop_front();
    }
    shared = kinematics;
    if (dist.position_noise_m > 0) {
      const bool planar = s.law == FormationLaw::kApf && s.apf.planar;
      DrawNormals(
          &noise, !planar, box_muller, &draws,
          [&](int i, const Vec3& draw) { shared[i].pos_ned_m += dist.position_noise_m * draw; }, n);
    }
    link.push_back(std::move(shared));
    const double seen_time_s = t - static_cast<double>(link.size() - 1) * link_every * dt;
    // Law variant (off at 0): the APF's shared data dead-reckoned by (a fraction
    // of) its age, every state of the instant alike, so that the field stays one
    // consistent instant.
    reckoned.clear();  // capacity kept from tick to tick
    if (!pid_link && s.apf.latency_compensation > 0 && seen_time_s < t) {
      const double age_s = s.apf.latency_compensation * (t - seen_time_s);
      for (const Kinematics& k : link.front()) {
        reckoned.push_back(DeadReckoned(k, age_s, s.apf.latency_compensation_turn));
      }
    }
    const std::vector<Kinematics>& seen = reckoned.empty() ? link.front() : reckoned;
    for (int i = 1; pid_link && i < n; ++i) {
      Craft& c = crafts[i];
      if (step == 0) c.leader_packet = seen[0];  // what it starts with, in any case
      if (c.mode != FollowerMode::kFormation) continue;
      if (dist.dropout_probability > 0 && dropout.Uniform() < dist.dropout_probability) {
        c.dropped = true;
        continue;  // lost: the follower keeps extrapolating the last packet
      }
      c.dropped = false;
      c.data_time_s = seen_time_s;
      c.leader_packet = seen[0];
    }
    std::optional<InstantFrame> frame;  // worked out for the first follower that needs it
    for (int i = 1; !pid_link && i < n; ++i) {
      Craft& c = crafts[i];
      if (c.mode != FollowerMode::kFormation) continue;
      if (!s.world.obstacles.empty()) Detect(i);  // on board: whatever the link does
      if (dist.dropout_probability > 0 && dropout.Uniform() < dist.dropout_probability) {
        c.dropped = true;
        continue;  // this tick's message is lost: the last command stays
      }
      c.dropped = false;
      c.data_time_s = seen_time_s;
      // The whole field is built and solved from one instant's shared data (the
      // follower's own report included), so that with latency the answer is old
      // but consistent.
      if (!frame) frame = FrameOf(s, seen[0], shape);
      FieldInto(s, seen, i, t, shape, *frame, &tick_field);
      c.apf = SolveApf(tick_field, s.apf.grid, s.apf.solver, s.apf.velocity, seen[i].pos_ned_m,
                       seen[i].psi_rad);
      if (s.apf.predictive.On()) Avoid(seen, i);
      // Local-minimum watch: far from the slot with the attraction cancelled.
      const double e =
          (SlotAt(lk(), leader_rotation, shape.slots[i - 1]) - kinematics[i].pos_ned_m).norm();
      // The exact force at the follower's position: the grid's nearest-point
      // answer hops between cells around an equilibrium.
      const bool far = e > s.stall.distance_factor * s.metrics.formation_tolerance_m;
      const bool stuck =
          far && AnalyticGradient(tick_field, tick_field.rotation.transpose() *
                                                  (seen[i].pos_ned_m - tick_field.origin_ned_m))
                         .norm() < s.stall.force_ratio * s.apf.k_a * e;
      c.stalled_s = stuck ? c.stalled_s + apf_every * dt : 0.0;
      if (s.stall.enabled && c.stalled_s >= s.stall.time_s - 1e-9 &&
          result.status == RunStatus::kOk) {
        result.status = RunStatus::kStalled;
        Event ev = StartEvent(EventKind::kStall, i, -1, -1, t - c.stalled_s, kinematics);
        ev.duration_s = c.stalled_s;
        ev.worst = e;
        ev.worst_time_s = t;
        Place(&ev, kinematics[i].pos_ned_m);
        Record(ev);
        std::ostringstream why;
        why << std::setprecision(4) << Label(i) << " stalled in a local minimum " << e
            << " m from its slot for " << c.stalled_s << " s at t=" << t << " s";
        result.message = why.str();
      }
    }
    if (result.status != RunStatus::kOk) return false;
  }
  return true;
}

void Flight::Avoid(const std::vector<Kinematics>& seen, int i) {
  // What follower i knows: every obstacle at t (the world's, as its field's), and with
  // `aircraft` the leader and the other followers as the shared data has them; within the
  // sensing range, or the grid's half extent when the scenario sets none.
  const PredictiveAvoidanceSpec& pa = s.apf.predictive;
  threats.clear();
  for (const Obstacle& o : s.world.obstacles) {
    threats.push_back({CentreAt(o, t), o.velocity_ned_mps, o.radius_m, pa.buffer_m, 1.0, false});
  }
  if (pa.aircraft) {
    for (int j = 0; j < n; ++j) {
      if (j == i) continue;
      // Half the avoidance against a follower that flies the law too, all of it otherwise.
      const bool avoids = j > 0 && crafts[j].mode == FollowerMode::kFormation;
      threats.push_back({seen[j].pos_ned_m, seen[j].vel_ned_mps, s.metrics.collision_distance_m,
                         pa.aircraft_buffer_m, avoids ? 0.5 : 1.0, j == 0 || avoids});
    }
  }
  const double range = std::isfinite(s.world.sensing_range_m) ? s.world.sensing_range_m
                                                              : s.apf.grid.half_extent_xy_m;
  // With `turn`, the formation's turn rate: the leader's coordinated turn, g tan(phi) / V.
  const Kinematics& l = seen[0];
  const double omega = pa.turn && l.speed_mps > 0 ? kG0 * math::Tan(l.phi_rad) / l.speed_mps : 0.0;
  (void)AvoidPredicted(pa, s.apf.velocity, s.apf.planar, apf_every * dt, range,
                       {seen[i].pos_ned_m, seen[i].vel_ned_mps, seen[i].psi_rad, omega},
                       seen[0].vel_ned_mps, threats, &crafts[i].apf, &avoid_scratch);
}

// Follower i's first detection of each obstacle, at a link tick, from the state at t: the
// obstacle's surface within the sensing range (the grid's half extent when the scenario sets
// none, as the predictive variant's); then whether one velocity in its box would avoid it.
void Flight::Detect(int i) {
  const std::size_t obstacles = s.world.obstacles.size();
  if (first_sensed_s.size() < static_cast<std::size_t>(n) * obstacles) {
    // Obstacles join the world as the run goes: re-laid out follower-major for the new count.
    const std::size_t before = n > 0 ? first_sensed_s.size() / static_cast<std::size_t>(n) : 0;
    std::vector<double> when(static_cast<std::size_t>(n) * obstacles,
                             std::numeric_limits<double>::quiet_NaN());
    std::vector<char> could(when.size(), 0);
    for (int f = 0; f < n; ++f) {
      for (std::size_t o = 0; o < before; ++o) {
        when[f * obstacles + o] = first_sensed_s[f * before + o];
        could[f * obstacles + o] = avoidable_when_sensed[f * before + o];
      }
    }
    first_sensed_s = std::move(when);
    avoidable_when_sensed = std::move(could);
  }
  const double range = std::isfinite(s.world.sensing_range_m) ? s.world.sensing_range_m
                                                              : s.apf.grid.half_extent_xy_m;
  const PredictiveAvoidanceSpec& pa = s.apf.predictive;
  const double horizon = pa.On() ? pa.horizon_s : std::numeric_limits<double>::infinity();
  const double scale = pa.On() ? pa.cap_scale : s.apf.velocity.avoidance_cap_scale;
  const Kinematics& me = kinematics[i];
  for (std::size_t o = 0; o < obstacles; ++o) {
    const std::size_t k = static_cast<std::size_t>(i) * obstacles + o;
    if (!std::isnan(first_sensed_s[k])) continue;
    const Obstacle& ob = s.world.obstacles[o];
    const Vec3 centre = CentreAt(ob, t);
    if ((centre - me.pos_ned_m).norm() - ob.radius_m > range) continue;
    first_sensed_s[k] = t;
    avoidable_when_sensed[k] =
        AvoidableByTheBox(me.pos_ned_m, me.psi_rad, lk().vel_ned_mps, centre, ob.velocity_ned_mps,
                          ob.radius_m, s.apf.velocity.cap_mps * scale, horizon, s.apf.planar);
  }
}

void Flight::Gusts() {
  // Turbulence: first-order Gauss-Markov gusts, drawn at their own rate.
  if (gust_every > 0 && step % gust_every == 0) {
    DrawNormals(
        &wind, true, box_muller, &draws,
        [&](int i, const Vec3& draw) {
          Craft& c = crafts[i];
          c.gust_ned_mps = gust_decay * c.gust_ned_mps + gust_sd * draw;
        },
        n);
    drift_due = true;
  }
}

bool Flight::OverBudget() {
  if ((max_steps > 0 && step >= max_steps) ||
      (wall_budget && step % 1000 == 0 && std::chrono::steady_clock::now() > deadline)) {
    const bool steps_out = max_steps > 0 && step >= max_steps;
    result.status = steps_out ? RunStatus::kStepBudget : RunStatus::kTimeout;
    std::ostringstream why;
    why << std::setprecision(6) << "run exceeded its ";
    if (steps_out) {
      why << "step budget of " << opt.max_steps << " steps";
    } else {
      why << "wall-clock budget of " << opt.wall_budget_s << " s";
      if (batch_size > 1) {
        why << " (" << opt.wall_budget_s * batch_size << " s in its batch of " << batch_size
            << " runs flown side by side)";
      }
    }
    why << " at t=" << t << " s";
    result.message = why.str();
    return true;
  }
  return false;
}

/// The squared length above which a metric that only changes below `reach` surely stays as it
/// is, rounding included, so that it needs no square root: +inf for an infinite reach and for
/// an open event (`open`), which every step updates; NaN for a NaN reach, which no length is
/// above (as no NaN length is above any).
double Beyond2(double reach, bool open) {
  return open ? std::numeric_limits<double>::infinity() : laws::Beyond2(reach);
}

/// A zone's shape for the world checks' laws.
laws::ZoneShape<double> ShapeOf(const NoFlyZone& z) {
  return {z.centre_ne_m.x(), z.centre_ne_m.y(), z.radius_m, z.floor_m, z.ceiling_m};
}

std::vector<std::pair<int, int>> Flight::Pairs() const {
  std::vector<std::pair<int, int>> out;
  for (const PairSeparation& pr : m.pairs) out.emplace_back(pr.a, pr.b);
  return out;
}

void Flight::BindNear(NearStage* stage, int l) {
  near = stage;
  near_lane = l;
  near_ran = false;
  if (!stage) return;
  *stage->Sep(l) = separation_limit_m;
  for (int z = 0; z < n_zones; ++z) {
    const laws::ZoneShape<double> g = ShapeOf(s.world.no_fly_zones[z]);
    const double geometry[5] = {g.north, g.east, g.radius, g.floor, g.ceiling};
    for (int j = 0; j < 5; ++j) stage->Zone(l, z)[j * NearStage::kRuns] = geometry[j];
  }
  ExchangeNear(true);
}

void Flight::SyncNear() {
  if (near) ExchangeNear(false);
}

void Flight::ExchangeNear(bool in) {
  constexpr int r = NearStage::kRuns;
  const int l = near_lane;
  auto move = [in](double& own, double& staged) {
    if (in) {
      staged = own;
    } else {
      own = staged;
    }
  };
  double *beyond2 = near->Beyond2(l), *least = near->Least(l), *when = near->When(l),
         *inside = near->Inside(l);
  for (std::size_t q = 0; q < n_pairs; ++q) {
    move(pair_beyond2[q], beyond2[q * r]);
    move(m.pairs[q].min_m, least[q * r]);
    move(m.pairs[q].time_s, when[q * r]);
  }
  for (int z = 0; z < n_zones; ++z) {
    ObjectClearance& run = m.no_fly_clearance[z];
    double* staged = near->ZoneLeast(l, z);
    double who = run.aircraft;
    move(run.min_m, staged[0]);
    move(who, staged[r]);
    move(run.time_s, staged[2 * r]);
    run.aircraft = static_cast<int>(who);
    for (int i = 0; i < n; ++i) {
      const std::size_t slot = static_cast<std::size_t>(z) * n + i, k = n_pairs + slot;
      move(object_beyond2[slot], beyond2[k * r]);
      move(clearance[slot].min_m, least[k * r]);
      move(clearance[slot].time_s, when[k * r]);
      move(clearance[slot].inside_s, inside[k * r]);
    }
  }
}

void Flight::WorldMetrics() {
  // Metrics at t that involve more than one aircraft or the world, from the positions at t
  // (kinematics holds them until the next Sense). A check changes its metrics only where its
  // distance is not beyond its threshold (laws::PairCheck, ZoneCheck: its least, when and
  // time inside); what it must then look at, its events and its threshold with them, is done
  // here (attend). In a world stage (BindNear), the stage ran the checks' laws of this step for
  // eight runs at once, and only the checks it marked are attended, in the same order: pairs,
  // then the zones' clearances zone by zone; then the obstacles'.
  if (near && !near_ran) throw std::logic_error("WorldMetrics: the world stage did not run");
  const bool staged = near_ran;
  near_ran = false;
  constexpr int r = NearStage::kRuns;
  const double sep = separation_limit_m;
  auto attend_pair = [&](std::size_t q, double least, double* beyond2) {
    const PairSeparation& pr = m.pairs[q];
    const Vec3& pa = kinematics[pr.a].pos_ned_m;
    const Vec3& pb = kinematics[pr.b].pos_ned_m;
    const double d = std::sqrt((pa - pb).squaredNorm());  // PairCheck's
    const bool within = d < sep;
    if (within || open_separation.on[q]) {
      const Vec3 mid = 0.5 * (pa + pb);
      Track(&open_separation, q, within, d, mid, EventKind::kSeparation, pr.a, pr.b, -1);
      const bool hit = d < s.metrics.collision_distance_m;
      if (hit || open_collision.on[q]) {
        Track(&open_collision, q, hit, d, mid, EventKind::kCollision, pr.a, pr.b, -1);
      }
    }
    *beyond2 = Beyond2(std::max(least, sep), open_separation.on[q]);
  };
  // Every aircraft's clearances, the leader's included (its own events). The run's
  // obstacle and no-fly metrics are the followers' business: the manned leader
  // flies its schedule and avoids nothing.
  bool any_inside = false;
  const bool interval = step < steps;  // the clearances hold over [t, t + dt)
  auto attend_zone = [&](int z, int i, double c, double least, double* beyond2) {
    const std::size_t slot = static_cast<std::size_t>(z) * n + i;
    if (c < 0.0 || open_object.on[slot]) {
      Track(&open_object, slot, c < 0.0, c, kinematics[i].pos_ned_m, EventKind::kNoFlyEntry, i, -1,
            z);
    }
    *beyond2 =
        Beyond2(std::max(least, 0.0) + s.world.no_fly_zones[z].radius_m, open_object.on[slot]);
    if (i > 0 && c < 0.0) {
      any_inside = true;
      if (c < m.no_fly_deepest.min_m) m.no_fly_deepest = {i, c, t};
    }
  };
  // Check k: pair k, then zone z's clearance of aircraft i at n_pairs + z * n + i.
  const std::uint64_t look = staged ? *near->Look(near_lane) : 0;
  const std::uint64_t pair_checks =
      n_pairs >= 64 ? ~std::uint64_t{0} : (std::uint64_t{1} << n_pairs) - 1;
  if (staged) {
    const double* least = near->Least(near_lane);
    double* beyond2 = near->Beyond2(near_lane);
    for (std::uint64_t b = look & pair_checks; b != 0; b &= b - 1) {
      const int q = std::countr_zero(b);
      attend_pair(q, least[q * r], &beyond2[q * r]);
    }
  } else {
    for (std::size_t q = 0; q < n_pairs; ++q) {
      PairSeparation& pr = m.pairs[q];
      const double d2 = (kinematics[pr.a].pos_ned_m - kinematics[pr.b].pos_ned_m).squaredNorm();
      if (laws::PairCheck<double>(d2, sep, t, &pr.min_m, &pr.time_s, &pair_beyond2[q])) {
        attend_pair(q, pr.min_m, &pair_beyond2[q]);
      }
    }
  }
  // Obstacles dropped during the run join after the pairs (the pair events of the step at
  // which one is dropped do not see it: StartEvent's phase), before the clearances.
  if (world_grew) {
    world_grew = false;
    GrowObjects();
    m.obstacle_clearance.resize(s.world.obstacles.size());
    touched.resize(s.world.obstacles.size() * n, 0);
  }
  if (staged) {
    const double* least = near->Least(near_lane);
    double* beyond2 = near->Beyond2(near_lane);
    for (std::uint64_t b = look & ~pair_checks; b != 0; b &= b - 1) {
      const int k = std::countr_zero(b);
      const int slot = k - static_cast<int>(n_pairs);
      const int z = slot / n, i = slot % n;
      const double c = laws::ZoneClearance<double>(kinematics[i].pos_ned_m.data(),
                                                   ShapeOf(s.world.no_fly_zones[z]),
                                                   true);  // ZoneCheck's
      attend_zone(z, i, c, least[k * r], &beyond2[k * r]);
    }
  } else {
    for (int z = 0; z < n_zones; ++z) {
      const laws::ZoneShape<double> zone = ShapeOf(s.world.no_fly_zones[z]);
      ObjectClearance& run = m.no_fly_clearance[z];
      for (int i = 0; i < n; ++i) {
        const std::size_t slot = static_cast<std::size_t>(z) * n + i;
        AircraftClearance& ac = clearance[slot];
        double c = 0.0;
        bool near_check = false;
        const bool look_at = laws::ZoneCheck<double>(kinematics[i].pos_ned_m.data(), zone, t, dt,
                                                     interval, &ac.min_m, &ac.time_s, &ac.inside_s,
                                                     &object_beyond2[slot], &c, &near_check);
        if (i > 0) {
          double who = run.aircraft;
          laws::LeastOf<double>(near_check, c, i, t, &run.min_m, &who, &run.time_s);
          run.aircraft = static_cast<int>(who);
        }
        if (look_at) attend_zone(z, i, c, ac.min_m, &object_beyond2[slot]);
      }
    }
  }
  // The obstacles' clearances (their centres at t).
  for (int q = n_zones; q < n_objects; ++q) {
    const int o = q - n_zones;
    const Obstacle& ob = s.world.obstacles[o];
    const Vec3 centre = CentreAt(ob, t);
    for (int i = 0; i < n; ++i) {
      const Vec3& pos = kinematics[i].pos_ned_m;
      const std::size_t slot = static_cast<std::size_t>(q) * n + i;
      // Every figure below changes only at a clearance under max(least so far, 0) (a
      // follower's least bounds the obstacle's from above); the clearance is at least the
      // distance to the centre less the radius.
      if ((pos - centre).squaredNorm() > object_beyond2[slot]) continue;
      AircraftClearance& ac = clearance[slot];
      const bool open = open_object.on[slot];
      const double c = Clearance(ob, t, pos);
      if (c < ac.min_m) {
        ac.min_m = c;
        ac.time_s = t;
      }
      if (c < 0.0 && interval) ac.inside_s += dt;
      if (c < 0.0 || open) {
        Track(&open_object, slot, c < 0.0, c, pos, EventKind::kObstacleContact, i, -1, o);
      }
      object_beyond2[slot] = Beyond2(std::max(ac.min_m, 0.0) + ob.radius_m, open_object.on[slot]);
      if (i == 0) continue;
      if (c < m.obstacle_clearance[o].min_m) m.obstacle_clearance[o] = {i, c, t};
      if (c < 0.0) touched[o * n + i] = 1;
    }
  }
  if (any_inside && interval) m.no_fly_time_inside_s += dt;  // the interval [t, t + dt)
  ++recorded;
  last_recorded_s = t;
}

void Flight::Guidance() {
  // Every aircraft: its targets from the state at t, its slot error at t. Nothing here reads
  // another aircraft's state (the leader's comes from `leader`), so the update stays
  // synchronous.
  tracing = trace && (step % std::max(1, opt.trace_every) == 0 || step == steps);
  advance_ = step < steps;
  all_in_slot = n > 1;
  any_sat = false;
  left_envelope = -1;  // the first aircraft whose new state is outside the envelope
  // The loops' state at t + dt is read only by a traced step's samples and by the schedule
  // entries and commands applied at its start (ApplyDueEntries' tests: a command not yet
  // pulled is pulled only once the pending one is applied), and the stage writes it back only
  // then (AircraftLane::full_state). Any other reader of a loop's state or condition must join
  // this rule: a traced step writes the whole condition at t + dt, while the state may stay at t.
  const long next = step + 1;
  const double next_t = next * dt + 1e-9;  // ApplyDueEntries' t + 1e-9 at the next step
  const bool full_state = (trace && (next % std::max(1, opt.trace_every) == 0 || next == steps)) ||
                          pending_due_s <= next_t || entry_due_s <= next_t;
  // The slot errors first, side by side (their square roots overlap).
  crafts[0].slot_error_m = std::numeric_limits<double>::quiet_NaN();
  for (int i = 1; i < n; ++i) {
    Craft& c = crafts[i];
    c.slot_error_m =
        c.mode == FollowerMode::kFormation
            ? (SlotAt(lk(), leader_rotation, shape.slots[i - 1]) - kinematics[i].pos_ned_m).norm()
            : std::numeric_limits<double>::quiet_NaN();
  }
  for (int i = 0; i < n; ++i) {
    Craft& c = crafts[i];
    AircraftLoop& a = c.loop;
    AircraftLane& al = *lanes[i];
    const bool in_formation = i > 0 && c.mode == FollowerMode::kFormation;
    al.full_state = full_state;
    al.kinematics = &kinematics_next[i];
    if (in_formation) {
      const Vec3& slot = shape.slots[i - 1];
      if (law == FormationLaw::kPid) {
        LeaderData seen_leader = leader;
        if (pid_link) {
          // The last packet, dead-reckoned by its age at its own velocity: the
          // least a position law needs to fly on a link of one packet per second.
          const Kinematics k = DeadReckoned(c.leader_packet, t - c.data_time_s);
          seen_leader = {k.pos_ned_m, k.psi_rad, k.speed_mps, -k.vel_ned_mps.z(), k.vel_ned_mps};
        }
        const Kinematics& me = kinematics[i];  // the loop's position and heading
        const FormationErrors e = PidFormationErrors(seen_leader, slot, me.pos_ned_m, me.psi_rad);
        const FormationPidStep fs =
            UpdatePidFormation(s.formation_pid, c.formation, e, seen_leader, me.psi_rad, dt);
        c.formation = fs.memory;
        c.targets = fs.targets;
      } else {
        // The APF law's formation control: in the aircraft stage, ahead of the autopilot.
        al.SetFormation(c.apf, leader, kinematics[i].vel_ned_mps.head<2>(), slot.z());
      }
      c.sq_error_sum += c.slot_error_m * c.slot_error_m;
      ++c.error_samples;
      all_in_slot = all_in_slot && c.slot_error_m <= formation_tolerance_m;
    } else if (i > 0) {
      all_in_slot = false;
    }
    if (tracing) {
      const FlightCondition& f = a.f;
      samples[i] = {a.x.pos_ned_m, f.phi_rad, f.theta_rad, f.psi_rad, f.speed_mps,   f.alpha_rad,
                    f.beta_rad,    {},        {},          {},        c.slot_error_m};
    }
    if (!in_formation || law != FormationLaw::kApf) al.SetTargets(c.targets, 0.0);
    al.SetAutopilot(in_formation ? &formation_autopilot
                    : i == 0     ? &leader_autopilot
                                 : &s.autopilot);
    if (drift_due) al.SetDrift(dist.wind_mean_ned_mps + c.gust_ned_mps);
  }
  drift_due = false;  // the lanes keep it (across a rebinding too)
}

void Flight::AircraftMetrics() {
  // Per-aircraft metrics and events of the step.
  const double peak_load = peak_load_factor;
  for (int i = 0; i < n; ++i) {
    Craft& c = crafts[i];
    const AircraftLoop& a = c.loop;
    const AircraftStepMetrics& sm = step_metrics[i];
    if (tracing) {
      samples[i].targets = c.targets;  // the formation control's came from the aircraft stage
      samples[i].ap = a.ap;
      samples[i].actuators = a.u;
    }
    if (sm.bank_rad > peak_bank_rad) {
      peak_bank_rad = sm.bank_rad;
      m.peak_bank_rad = sm.bank_rad;
      m.peak_bank_aircraft = i;
      m.peak_bank_time_s = t;
    }
    if (sm.load_factor > peak_load_factor) {
      peak_load_factor = sm.load_factor;
      m.peak_load_factor = sm.load_factor;
      m.peak_load_factor_aircraft = i;
      m.peak_load_factor_time_s = t;
    }
    if (sm.saturated) {
      ++c.saturated_steps;
      any_sat = true;
      c.last_saturated_s = t;
    }
    if (!sm.inside && left_envelope < 0) left_envelope = i;
  }
  // The aircraft stage's load floor (AircraftLane::load_floor): the run's peak.
  if (peak_load_factor != peak_load) {
    for (AircraftLane* l : lanes) l->SetLoadFloor(peak_load_factor);
  }
  if (any_sat) ++sat_steps_any;
  if (reach_open) {
    for (int i = 1; i < n; ++i) {
      Craft& c = crafts[i];
      if (c.slot_error_m > c.window_worst_m)
        c.window_worst_m = c.slot_error_m, c.window_worst_s = t;
      if (!(c.slot_error_m <= formation_tolerance_m)) {
        c.in_slot_since_s = std::numeric_limits<double>::quiet_NaN();
      } else if (std::isnan(c.in_slot_since_s)) {
        c.in_slot_since_s = t;
      }
    }
    if (all_in_slot) {
      if (!in_slot_since) in_slot_since = t;
      if (t - *in_slot_since >= formation_hold_s - 1e-9) {
        FormationReach& reach = m.formations.back();
        reach.reached_after_s = *in_slot_since - reach.commanded_s;
        reach_open = false;
        if (opt.observer.formation_reached) opt.observer.formation_reached(t, reach);
      }
    } else {
      in_slot_since.reset();
    }
  }
}

void Flight::EnvelopeExit() {
  if (left_envelope >= 0 && result.status == RunStatus::kOk) {
    // Only a run that ends here pays for its message.
    const int i = left_envelope;
    const AircraftState& x = crafts[i].loop.x;
    const EnvelopeLimits& env = s.envelope;
    std::ostringstream why;
    why << std::setprecision(4) << Label(i);
    result.status = RunStatus::kEnvelope;
    if (!Finite(x)) {
      result.status = RunStatus::kNonFinite;
      why << " state became non-finite at t=" << t + dt << " s (step " << step + 1 << ")";
    } else if (std::abs(x.lon[0]) > env.speed_deviation_mps) {
      why << " speed deviation " << x.lon[0] << " m/s exceeds " << env.speed_deviation_mps
          << " at t=" << t + dt << " s";
    } else if (std::abs(x.lon[1]) > env.alpha_deviation_rad) {
      why << " alpha deviation " << ToDeg(x.lon[1]) << " deg exceeds "
          << ToDeg(env.alpha_deviation_rad) << " at t=" << t + dt << " s";
    } else if (std::abs(x.lat[3]) > env.bank_rad) {
      why << " bank " << ToDeg(x.lat[3]) << " deg exceeds " << ToDeg(env.bank_rad)
          << " at t=" << t + dt << " s";
    } else {
      why << " pitch deviation " << ToDeg(x.lon[3]) << " deg exceeds "
          << ToDeg(env.pitch_deviation_rad) << " at t=" << t + dt << " s";
    }
    result.message = why.str();
    Event ev = StartEvent(
        result.status == RunStatus::kNonFinite ? EventKind::kNonFinite : EventKind::kEnvelopeExit,
        i, -1, -1, t + dt, kinematics_next);
    ev.worst = std::numeric_limits<double>::quiet_NaN();
    ev.worst_time_s = t + dt;
    Place(&ev, kinematics[i].pos_ned_m);
    Record(ev);
  }
}

RunResult Flight::Finish() {
  SyncNear();
  near = nullptr;
  for (OpenEvents* open : {&open_collision, &open_separation, &open_object}) {
    for (std::size_t k = 0; k < open->on.size(); ++k) {
      if (open->on[k]) CloseEvent(open, k, last_recorded_s);
    }
  }
  CloseFormationWindow();
  // Clearances aircraft-major, obstacles then zones.
  for (int i = 0; i < n; ++i) {
    for (int q = n_zones; q < n_objects; ++q) m.clearances.push_back(clearance[q * n + i]);
    for (int q = 0; q < n_zones; ++q) m.clearances.push_back(clearance[q * n + i]);
  }
  result.steps = std::min(step, steps);
  result.end_time_s = result.steps * dt;
  for (std::size_t u = 0; u < exposed_steps.size(); ++u) {
    HoldExposure(u, result.steps);
    Exposure e;
    if (u < static_cast<std::size_t>(n)) {
      e.a = static_cast<int>(u);
    } else {
      e.a = m.pairs[u - n].a;
      e.b = m.pairs[u - n].b;
    }
    e.flown_s = result.steps * dt;  // every unit flies the whole run
    for (int k = 0; k < kExposedCount; ++k) e.held_s[k] = exposed_steps[u][k] * dt;
    m.exposure.push_back(e);
  }
  const double counted = static_cast<double>(std::max(recorded, 1L));
  m.min_separation = m.pairs.empty() ? PairSeparation{} : m.pairs.front();
  for (const PairSeparation& pr : m.pairs) {
    if (pr.min_m < m.min_separation.min_m) m.min_separation = pr;
    if (pr.min_m < s.metrics.collision_distance_m) ++m.collisions;
  }
  double sq = 0;
  long samples_n = 0;
  for (int i = 0; i < n; ++i) {
    const Craft& c = crafts[i];
    m.saturation_fraction_per_aircraft.push_back(c.saturated_steps / counted);
    if (i > 0) {
      m.rms_formation_error_per_follower_m.push_back(
          c.error_samples ? std::sqrt(c.sq_error_sum / c.error_samples)
                          : std::numeric_limits<double>::quiet_NaN());
      sq += c.sq_error_sum;
      samples_n += c.error_samples;
    }
  }
  m.rms_formation_error_m =
      samples_n ? std::sqrt(sq / samples_n) : std::numeric_limits<double>::quiet_NaN();
  m.saturation_fraction = sat_steps_any / counted;
  for (char c : touched) m.obstacle_collisions += c;
  return std::move(result);
}

/// Flies `flights` side by side to their ends, each stage per flight but the two lane stages,
/// which every flight still in the air shares: one PilotStage over their guided leaders, one
/// AircraftStage over all their aircraft (with the APF followers' formation control). A lane
/// steps exactly what it would alone, so each flight's bits are those of flying it alone. `done(k)`
/// receives flight k when it ends; a flight whose stage throws is handed to `failed(k, what)` and
/// leaves the others flying, unless `failed` is empty, when the exception propagates.
void Fly(std::span<const std::unique_ptr<Flight>> flights, const PreparedPlant& plant,
         const std::function<void(std::size_t)>& done,
         const std::function<void(std::size_t, const char*)>& failed) {
  if (flights.empty()) return;
  const ScenarioSpec& s0 = flights[0]->spec();
  AircraftStage stage(s0, plant);
  PilotStage pilot(stage.path());
  std::vector<PilotLane> pilots;
  std::vector<std::size_t> live(flights.size());
  for (std::size_t k = 0; k < live.size(); ++k) live[k] = k;
  std::vector<AircraftLane> lanes, next;
  NearStage near;
  bool near_on = false;
  const RandomStream::BoxMuller box_muller = BoxMullerOf(stage.path());
  for (const std::unique_ptr<Flight>& f : flights) f->box_muller = box_muller;
  // The stage's lanes: every live flight's aircraft, aircraft-major (every flight's leader,
  // then every flight's first follower, ...), so that with eight flights a block holds one
  // aircraft of each and the leaders' block skips the formation control. A flight that ends
  // leaves its lanes; the stage puts the memories it keeps back into the loops and takes them
  // again.
  auto bind = [&] {
    stage.Sync();
    for (std::size_t k : live) flights[k]->SyncNear();  // the world checks' state, back
    next.clear();
    std::size_t most = 0;
    for (std::size_t k : live) most = std::max(most, flights[k]->lanes.size());
    for (std::size_t i = 0; i < most; ++i) {
      for (std::size_t k : live) {
        if (i < flights[k]->lanes.size()) next.push_back(*flights[k]->lanes[i]);
      }
    }
    lanes.swap(next);
    std::size_t at = 0;
    for (std::size_t i = 0; i < most; ++i) {
      for (std::size_t k : live) {
        if (i < flights[k]->lanes.size()) flights[k]->lanes[i] = &lanes[at++];
      }
    }
    stage.Bind(lanes);
    // Eight flights alike (aircraft and zones; a flight's pairs are all pairs of its aircraft,
    // in one order): block i holds aircraft i of flight live[l] in lane l, and the world
    // metrics' checks run on the blocks (NearStage).
    near_on = live.size() == NearStage::kRuns;
    const Flight& first = *flights[live.front()];
    const std::vector<std::pair<int, int>> pairs = first.Pairs();
    near_on =
        near_on && NearStage::Fits(first.aircraft(), static_cast<int>(pairs.size()), first.zones());
    for (std::size_t k : live) {
      const Flight& f = *flights[k];
      near_on = near_on && f.aircraft() == first.aircraft() && f.zones() == first.zones();
    }
    if (near_on) near.Bind(first.aircraft(), pairs, first.zones());
    for (std::size_t l = 0; l < live.size(); ++l) {
      flights[live[l]]->BindNear(near_on ? &near : nullptr, static_cast<int>(l));
    }
  };
  // Runs one part of every live flight's step; drops (and rebinds without) those it ends.
  auto each = [&](auto&& part) {
    bool ended = false;
    std::erase_if(live, [&](std::size_t k) {
      auto fly = [&] {
        const bool on = part(*flights[k]);
        if (!on) done(k);
        return on;
      };
      bool on = false;
      if (!failed) {
        on = fly();
      } else {
        try {
          on = fly();
        } catch (const std::exception& e) {
          failed(k, e.what());
        } catch (...) {
          failed(k, "unknown exception");
        }
        if (!on) flights[k]->BindNear(nullptr, 0);  // it leaves the world stage, unsynced
      }
      ended = ended || !on;
      return !on;
    });
    if (ended && !live.empty()) bind();
  };
  bind();
  // Two passes over the flights a step, after the first step's start (sensing, into the pilot
  // stage's lanes): after the pilot stage (every guided leader's heading target at t, which the
  // events of the step read: StartEvent, the leader turning), probe, link, gusts, budget and
  // guidance; then, after the world stage and the aircraft stage, the world metrics' events
  // and the end of the step, and the start of the next one, flight by flight.
  auto start = [&](Flight& f) {
    f.Start(&pilots);
    return true;
  };
  pilots.clear();
  each(start);
  while (!live.empty()) {
    if (!pilots.empty()) pilot.Step(pilots);
    each([](Flight& f) {
      if (!f.Before()) return false;
      f.Guidance();
      return true;
    });
    if (live.empty()) break;
    // Formation control, control and dynamics: the aircraft stage, every aircraft side by side
    // in SIMD lanes.
    bool outputs = false;
    for (std::size_t k : live) outputs = outputs || flights[k]->tracing_step();
    const Flight& first = *flights[live.front()];
    const bool advance = first.advance();
    // The world metrics' checks at t, from the positions before the advance (the flights
    // attend to what they mark in After), for eight alike flights at once.
    if (near_on) {
      near.Run(stage, first.time(), first.spec().dt_s, advance);
      for (std::size_t k : live) flights[k]->NearComputed();
    }
    stage.Step(advance, outputs);
    pilots.clear();
    each([&](Flight& f) { return f.After() && start(f); });
  }
}

}  // namespace

RunResult Simulate(const ScenarioSpec& spec, const PreparedPlant& plant, const SimOptions& opt,
                   const TraceSink& trace, const CommandSource& commands) {
  CheckArithmetic();
  const std::unique_ptr<Flight> flight[1] = {std::make_unique<Flight>(spec, opt, trace, commands)};
  Fly(flight, plant, [](std::size_t) {}, {});
  return flight[0]->Finish();
}

bool FlyTogether(const ScenarioSpec& a, const ScenarioSpec& b, const PreparedPlant& plant) {
  // The stage's constants include the step, the APF control gains and planarity.
  return std::lround(a.duration_s / a.dt_s) == std::lround(b.duration_s / b.dt_s) &&
         AircraftStage(a, plant, SimdPath::kScalar).Shares(b, plant);
}

void SimulateBatch(std::span<BatchRun> runs, const PreparedPlant& plant) {
  CheckArithmetic();
  for (const BatchRun& r : runs) {
    if (!r.spec) throw std::invalid_argument("SimulateBatch: a run without a scenario");
    if (!FlyTogether(*runs[0].spec, *r.spec, plant)) {
      throw std::invalid_argument("SimulateBatch: run '" + r.spec->name +
                                  "' cannot fly with the batch's first (FlyTogether)");
    }
  }
  const TraceSink no_trace;
  const CommandSource no_commands;
  std::vector<std::unique_ptr<Flight>> flights;
  std::vector<BatchRun*> of;  // per flight
  for (BatchRun& r : runs) {
    r.result.reset();
    r.error.clear();
    try {
      flights.push_back(std::make_unique<Flight>(*r.spec, r.options, no_trace, no_commands,
                                                 static_cast<int>(runs.size())));
      of.push_back(&r);
    } catch (const std::exception& e) {
      r.error = e.what();
    }
  }
  Fly(
      flights, plant, [&](std::size_t k) { of[k]->result = flights[k]->Finish(); },
      [&](std::size_t k, const char* what) { of[k]->error = what; });
}

TraceCsvWriter::TraceCsvWriter(std::ostream& out, int aircraft_count) : out_(out) {
  out_ << "time_s";
  for (int i = 0; i < aircraft_count; ++i) {
    const std::string a = Label(i);
    for (const char* col :
         {"north_m",        "east_m",     "altitude_m",    "phi_deg",      "theta_deg",
          "psi_deg",        "speed_mps",  "alpha_deg",     "beta_deg",     "cmd_heading_deg",
          "cmd_altitude_m", "cmd_vs_mps", "cmd_speed_mps", "ap_theta_deg", "ap_phi_deg",
          "elevator_deg",   "throttle",   "aileron_deg",   "rudder_deg",   "slot_error_m"}) {
      out_ << ',' << a << '_' << col;
    }
  }
  out_ << '\n';
}

void TraceCsvWriter::operator()(double time_s, const std::vector<TraceSample>& samples) {
  // The shortest text that reads back to the same double (a trace is for machines: plots,
  // comparisons with a replay).
  std::string line;
  auto put = [&line](double v) {
    char buf[32];
    line.append(buf, std::to_chars(buf, buf + sizeof buf, v).ptr);
  };
  put(time_s);
  constexpr double kNan = std::numeric_limits<double>::quiet_NaN();
  for (const TraceSample& s : samples) {
    for (const double v : {s.pos_ned_m.x(),
                           s.pos_ned_m.y(),
                           -s.pos_ned_m.z(),
                           ToDeg(s.phi_rad),
                           ToDeg(s.theta_rad),
                           ToDeg(s.psi_rad),
                           s.speed_mps,
                           ToDeg(s.alpha_rad),
                           ToDeg(s.beta_rad),
                           ToDeg(s.targets.heading_rad),
                           s.targets.hold_altitude ? s.targets.altitude_m : kNan,
                           s.targets.hold_altitude ? kNan : s.targets.vertical_speed_mps,
                           s.targets.speed_mps,
                           ToDeg(s.ap.theta_rad),
                           ToDeg(s.ap.phi_rad),
                           ToDeg(s.actuators.elevator_rad),
                           s.actuators.throttle,
                           ToDeg(s.actuators.aileron_rad),
                           ToDeg(s.actuators.rudder_rad),
                           s.slot_error_m}) {
      line += ',';
      put(v);
    }
  }
  line += '\n';
  out_ << line;
}

}  // namespace wingman
