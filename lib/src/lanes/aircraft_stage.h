#pragma once
/// Private to wingman_core: the aircraft stage of `Simulate` (docs/ARCHITECTURE.md, "The step in
/// lanes"): StepAircraft for any number of aircraft of one scenario's plant, side by side in the
/// SIMD lanes of a path, with the APF followers' formation control ahead of the autopilots.

#include <memory>
#include <span>

#include "lanes/step_kernel.h"
#include "wingman/formation.h"
#include "wingman/sim.h"
#include "wingman/simd.h"

namespace wingman {

/// A PID's gains in the kernel's order over steps of `dt_s` (laws::Pid): kp, ki, kd, the
/// derivative filter's gain, min, max.
inline void PutGains(const PidGains& g, double dt_s, double* out) {
  const double v[6] = {g.kp,      g.ki,     g.kd, laws::FilterGain(g.derivative_filter_s, dt_s),
                       g.out_min, g.out_max};
  for (int i = 0; i < 6; ++i) out[i] = v[i];
}

/// One aircraft in the aircraft stage: where the stage takes its loop from and writes its
/// results to, and (once bound) its column of the stage's rows, which its owner writes the
/// step's inputs into in place (the Set functions) before each Step: the drift at every step,
/// and either the targets and bank offset or an APF follower's formation inputs. Each input
/// stays as last set, across a rebinding too.
struct alignas(64) AircraftLane {
  // What the owner's guidance and the stage's scatter touch at every step first, in the
  // first of the lane's two lines.
  /// Set by AircraftStage::Bind: row r of this lane is column[r * lane::kMaxLanes].
  double* column{nullptr};
  /// Set: each Step that advances writes here the aircraft's kinematics at t + dt, with the
  /// ground velocity (the air velocity plus the drift), and writes the loop's state and
  /// condition only with `full_state`, or when the aircraft leaves the envelope (Sync always
  /// does). Unset: the loop's, at every step.
  Kinematics* kinematics{nullptr};
  bool full_state{true};
  /// Whether the formation control makes this lane's targets (SetFormation, SetTargets).
  bool formation{false};
  bool frame_attitude{false};  ///< see `frame`
  /// The gains in the stage's rows (read at Bind; SetAutopilot).
  const AutopilotGains* autopilot{nullptr};
  AircraftStepMetrics* metrics{nullptr};  ///< written
  /// Set (read at Bind): each Step that advances writes here sin and cos of psi at t + dt, and
  /// with `frame_attitude` of theta and phi too (SetLeaderRotationFrom's order).
  double* frame{nullptr};
  AircraftLoop* loop{nullptr};
  /// The formation control's targets are written here at steps with outputs (for the trace).
  AutopilotTargets* targets{nullptr};
  /// Read at Bind, then as SetLoadFloor sets it: the load factor to beat (the run's peak so
  /// far). A step whose load factor is surely below it, by a margin far above the rounding,
  /// reports NaN instead, and a block whose lanes all are skips the load factor's hypot.
  /// Unset: always worked out.
  const double* load_floor{nullptr};
  /// The formation control's memory: taken at Bind, kept by the stage, written back at Sync.
  ApfControlMemory* formation_memory{nullptr};
  /// Set by AircraftStage::Bind: the stage's step, which the gains' rows are for (PutGains).
  double dt_s{0};

  void SetDrift(const Vec3& d) {
    for (int i = 0; i < 3; ++i) Put(lane::kDrift0 + i, d[i]);
  }
  /// The targets and bank offset (UpdateAutopilot's).
  void SetTargets(const AutopilotTargets& t, double bank_offset_rad) {
    formation = false;
    Put(lane::kApfOn, 0.0);
    const double v[6] = {t.hold_altitude ? 1.0 : 0.0,
                         t.altitude_m,
                         t.vertical_speed_mps,
                         t.heading_rad,
                         t.sideslip_rad,
                         t.speed_mps};
    for (int i = 0; i < 6; ++i) Put(lane::kTarget0 + i, v[i]);
    Put(lane::kBankOffset, bank_offset_rad);
  }
  /// The formation control makes the targets and the bank offset (with what it leaves in the
  /// targets: no altitude hold, no sideslip) from UpdateApfControl's inputs that are not the
  /// follower's own state: its ground velocity at t, the leader's data, the slot's height and
  /// the APF's commands (held between ticks).
  void SetFormation(const ApfCommand& c, const LeaderData& leader, const Vec2& ground_ne_mps,
                    double slot_height_m) {
    if (!formation) {  // what stays while it lasts
      formation = true;
      Put(lane::kApfOn, 1.0);
      Put(lane::kTarget0, 0.0);
      Put(lane::kTarget0 + 1, AutopilotTargets{}.altitude_m);
      Put(lane::kTarget0 + 4, 0.0);
    }
    const double in[12] = {ground_ne_mps.x(),
                           ground_ne_mps.y(),
                           leader.vel_ned_mps.x(),
                           leader.vel_ned_mps.y(),
                           leader.heading_rad,
                           leader.speed_mps,
                           leader.vertical_speed_mps,
                           leader.pos_ned_m.z(),
                           slot_height_m,
                           c.forward_mps,
                           c.lateral_mps,
                           c.up_mps};
    for (int i = 0; i < 12; ++i) Put(lane::kApfIn0 + i, in[i]);
  }
  /// The autopilot's gains: written into the rows when `g` is not the pointer they hold.
  void SetAutopilot(const AutopilotGains* g) {
    if (g == autopilot) return;
    autopilot = g;
    PutGains(*g);
  }
  void SetLoadFloor(double floor) { Put(lane::kLoadFloor, floor); }
  /// The stage's formation control memory zeroed.
  void ResetFormationMemory() {
    for (int r = lane::kApfMem0; r < lane::kApfMem0 + 12; ++r) Put(r, 0.0);
  }

  void Put(int row, double v) const { column[row * lane::kMaxLanes] = v; }
  void PutGains(const AutopilotGains& g) const {
    const PidGains* pid[3] = {&g.altitude, &g.vertical_speed, &g.heading};
    for (int k = 0; k < 3; ++k) {
      double v[6];
      wingman::PutGains(*pid[k], dt_s, v);
      for (int i = 0; i < 6; ++i) Put(lane::kGain0 + 6 * k + i, v[i]);
    }
    Put(lane::kGain0 + 18, g.speed_limit_mps);
  }
};

/// The aircraft stage: each lane executes exactly the scalar path's operations, so the results
/// are bit for bit those of StepAircraft on every path, whatever the lanes' neighbours. Build
/// one per run or per batch of runs that share its constants (Shares; SimulateBatch); not
/// shared between threads.
///
/// The stage keeps its aircraft's state, memories and inputs in its own rows between steps.
/// `Bind` takes the state and memories from the loops, the gains and the load floor from their
/// pointers, and a lane's inputs from the column it held in this stage, if any (a rebinding);
/// it sets each lane's `column`. Each `Step` writes back the metrics, the loop's state and its
/// flight condition but gamma, the course, cos gamma and the altitude (or the kinematics:
/// AircraftLane::kinematics); with `outputs` also those, the autopilot output, the command and
/// the formation control's targets. `Sync` writes back all of these but the targets, and the
/// autopilot, inner-loop and formation memories. The span must outlive the binding.
class AircraftStage {
 public:
  /// Throws std::invalid_argument when this CPU cannot run `path`.
  AircraftStage(const ScenarioSpec& s, const PreparedPlant& plant,
                SimdPath path = ActiveSimdPath());
  ~AircraftStage();
  void Bind(std::span<AircraftLane> lanes);
  void Step(bool advance, bool outputs = true);
  void Sync();
  [[nodiscard]] SimdPath path() const { return path_; }
  /// Whether aircraft of `s` on `plant` can share this stage: the constants it holds (the
  /// plant in the kernel's layout, the step, the envelope, the APF control gains and
  /// planarity) are the same bits.
  [[nodiscard]] bool Shares(const ScenarioSpec& s, const PreparedPlant& plant) const;

 private:
  friend class NearStage;  // reads the blocks' positions (guidance_stage.h)
  struct Impl;
  std::unique_ptr<Impl> impl_;
  SimdPath path_;
};

}  // namespace wingman
