#pragma once
/// The fixed-step simulator: one leader and N followers, inner loops, autopilots and the
/// formation law at the dynamics rate, metrics accumulated while flying (Simulate,
/// SimulateBatch), and the frame and field functions it flies with.

#include <functional>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "wingman/result.h"
#include "wingman/scenario.h"
#include "wingman/simd.h"
#include "wingman/trace.h"

namespace wingman {

/// Everything derived once from a scenario's plant: LQR gains and the discretised matrices.
/// Read-only; share it between runs and threads.
struct PreparedPlant {
  InnerLoopGains gains;
  DiscreteAirframe discrete;
};
/// Throws std::runtime_error when the LQR design has no stabilising solution.
[[nodiscard]] PreparedPlant Prepare(const ScenarioSpec& s);

/// What one aircraft carries from one dynamics step to the next in `Simulate`.
struct AircraftLoop {
  AircraftState x;
  FlightCondition f{};  ///< of x, kept with it (one trigonometric evaluation per step)
  AutopilotMemory autopilot;
  InnerLoopMemory inner;
  AutopilotOutput ap;  ///< the autopilot output of the last step
  ActuatorCommand u;   ///< the saturated command of the last step
};

/// One aircraft's per-step quantities at t, for the run's metrics.
struct AircraftStepMetrics {
  double bank_rad{0};  ///< |phi|
  /// Normal load factor, from the state derivatives under the command; NaN when it is surely
  /// below the run's peak so far (the stage's load floor) and was not worked out.
  double load_factor{1};
  bool saturated{false};  ///< an actuator was clipped
  bool inside{true};      ///< after the advance: finite and inside the envelope
};

/// One aircraft-step, exactly what `Simulate` does for every aircraft at every dynamics step
/// (and what `BM_AircraftStep` measures): from the state at t, the autopilots (`targets`,
/// `bank_offset_rad` as in `UpdateAutopilot`), the LQR inner loops, the per-step metrics;
/// then, when `advance`, the exact ZOH step with navigation, the drift by the wind
/// `drift_ned_mps` over the step and the envelope check. Updates `a` in place; `a->f` must
/// be the condition of `a->x` (`Condition`). Uses `s.airframe`, `s.dt_s`, `s.envelope`.
/// The scalar path of the aircraft stage (lib/src/aircraft_stage.h), for one aircraft (it
/// builds a stage: in a loop, use the stage).
[[nodiscard]] AircraftStepMetrics StepAircraft(const ScenarioSpec& s, const PreparedPlant& plant,
                                               const AutopilotGains& autopilot,
                                               const AutopilotTargets& targets,
                                               double bank_offset_rad, const Vec3& drift_ned_mps,
                                               bool advance, AircraftLoop* a);

/// What the leader-side field generator knows of one aircraft.
struct Kinematics {
  Vec3 pos_ned_m{Vec3::Zero()};
  Vec3 vel_ned_mps{Vec3::Zero()};
  double speed_mps{0}, psi_rad{0}, theta_rad{0}, phi_rad{0};
};

/// Supplies run-time commands in time order (the joystick analogue); returns nullopt at the end.
/// Entries whose time is earlier than the simulated time are applied at once. The simulator
/// asks at the start of a step whenever it holds no pending entry, and applies entries due at
/// or before `t + 1e-9`. An entry with no manoeuvre, shape or follower mode changes nothing:
/// a source with nothing to say yet (`wingman live`) returns one timed at the next step and
/// is asked again then.
using CommandSource = std::function<std::optional<ScheduleEntry>()>;

/// Asks the simulator for one follower's potential field at a time (the `field` command):
/// at the first step at or after `time_s` the field is built, solved and handed to `sink`,
/// and the run stops there.
struct FieldProbe {
  double time_s{0};
  int follower{1};
  std::function<void(double t, const Field&, const ApfCommand&, const Vec3& follower_pos_ned_m)>
      sink;
};

/// Told what the simulator does as it does it, on the simulator's thread (`wingman live` shows
/// a run's events as the simulator records them, rather than deriving them again). Each is
/// optional.
struct SimObserver {
  /// An event at its start (`ended` false: kind, who, start, phase and circumstances set) and at
  /// its end (`ended` true: as Metrics::events keeps it). An event the simulator records whole
  /// (formation_unreached, stall, envelope_exit, non_finite) is told once, ended.
  std::function<void(const Event&, bool ended)> event;
  /// A shape held by every follower: Metrics::formations' last entry, reached_after_s set.
  std::function<void(double t, const FormationReach&)> formation_reached;
  /// A schedule entry (`scheduled`) or a command, applied at t, in the simulator's order.
  std::function<void(double t, const ScheduleEntry&, bool scheduled)> applied;
};

struct SimOptions {
  int trace_every{10};  ///< call the trace sink every this many steps (and at the last)
  std::optional<FieldProbe> probe;
  long max_steps{0};        ///< stop with kStepBudget after this many steps (0: no limit)
  double wall_budget_s{0};  ///< stop with kTimeout after this much wall-clock time (0: none)
  SimObserver observer{};
};

[[nodiscard]] Kinematics KinematicsOf(const AirframeParams& p, const AircraftState& x);

/// A state received over the link, dead-reckoned by its age: at its own velocity (position
/// only), or with `turning` along a coordinated turn at its bank (heading and velocity
/// turned by g tan(phi) / V times the age, the position on the arc). The PID law flies its
/// leader packets straight; the APF law's latency compensation (apf.latency_compensation)
/// propagates the shared data with apf.latency_compensation_turn.
[[nodiscard]] Kinematics DeadReckoned(const Kinematics& k, double age_s, bool turning = false);

/// Law variant apf.slot_assignment: the followers' positions and `shape`'s slots in the leader
/// frame (horizontal only in 2D) and their AssignSlots answer; `aircraft[0]` is the leader.
[[nodiscard]] std::vector<int> AssignShapeSlots(const ScenarioSpec& s,
                                                const std::vector<Kinematics>& aircraft,
                                                const FormationShape& shape);

/// The leader-frame rotation the APF uses for this scenario (heading only in 2D).
[[nodiscard]] Eigen::Matrix3d ApfLeaderRotation(const ScenarioSpec& s, const Kinematics& leader);

/// Where a slot is in NED: the leader frame of the formation law (heading-only for the PID law
/// and 2D APF; leader body axes for 3D APF with body_frame).
[[nodiscard]] Vec3 SlotPositionNed(const ScenarioSpec& s, const Kinematics& leader,
                                   const Vec3& slot);

/// Follower `follower`'s potential field at time t (Sect. VII.A: the leader's Objects
/// position calculator and Potential generator): attraction to its slot, repulsion from the
/// leader and the other followers with the radius of eqs 20-21, from the obstacles and the
/// no-fly zones within its sensing range. `aircraft[0]` is the leader. With
/// apf.time_to_contact_s, an obstacle's radius is ClosingSpeedRadius against the follower.
[[nodiscard]] Field BuildFollowerField(const ScenarioSpec& s,
                                       const std::vector<Kinematics>& aircraft, int follower,
                                       double t_s, const FormationShape& shape);

/// Simulates the scenario. A pure function of its inputs apart from the sink and source.
[[nodiscard]] RunResult Simulate(const ScenarioSpec& s, const PreparedPlant& plant,
                                 const SimOptions& opt = {}, const TraceSink& trace = {},
                                 const CommandSource& commands = {});

/// One run of a batch (SimulateBatch): its scenario and options in, its result or error out.
struct BatchRun {
  const ScenarioSpec* spec{nullptr};
  SimOptions options;
  std::optional<RunResult> result;  ///< set when the run flew to its end
  std::string error;                ///< what it threw, when it did not
};

/// Whether runs of `a` and `b` can fly in one batch on `plant`: the same number of steps and
/// constants that share one aircraft stage (AircraftStage::Shares: the plant, the step, the
/// envelope, the APF control gains and planarity).
[[nodiscard]] bool FlyTogether(const ScenarioSpec& a, const ScenarioSpec& b,
                               const PreparedPlant& plant);

/// Simulates runs side by side (docs/ARCHITECTURE.md, "Runs side by side"): every stage per
/// run but the aircraft stage (with the APF followers' formation control) and the leader's
/// pilot, which all the batch's runs share, so that
/// their aircraft fill the SIMD lanes. Each run's result is bit for bit Simulate's, whatever
/// the batch; a run that throws records its error and leaves the others flying. A run's
/// wall-clock budget is its own times the batch's size (the batch shares the clock). Throws
/// std::invalid_argument unless every run can fly with the first (FlyTogether).
void SimulateBatch(std::span<BatchRun> runs, const PreparedPlant& plant);

}  // namespace wingman
