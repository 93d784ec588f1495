// The aircraft stage (aircraft_stage.h): its aircraft's state and inputs in LaneData blocks,
// stepped by the kernel of the SIMD path in use (step_kernel.h, one source for every path),
// scattered back. StepAircraft is the stage with one aircraft on the scalar path.

#include <algorithm>
#include <array>
#include <cstring>
#include <functional>
#include <limits>
#include <memory>
#include <vector>

#include "lanes/aircraft_stage.h"
#include "lanes/guidance_stage.h"
#include "lanes/near_stage.h"
#include "lanes/step_kernel.h"
#include "model/plant.h"
#include "wingman/sim.h"

namespace wingman {

namespace lane {
void StepLanesScalar(const StageConstants& c, LaneData& d, int count, bool advance) {
  StepLanes<double>(c, d, count, advance);
}
void PilotLanesScalar(PilotData& d, int count) { PilotLanes<double>(d, count); }
void NormalLanesScalar(NormalData& d, int count) { NormalLanes<double>(d, count); }
void NearLanesScalar(const NearData& d) { NearLanes<double>(d); }
}  // namespace lane

namespace {

using lane::LaneData;

/// A PID's memory to and from four rows of a block (step_kernel.h, LoadPidMem).
template <class Block>
void PutPid(const PidMemory& m, int row, int l, Block& d) {
  d.v[row][l] = m.integral;
  d.v[row + 1][l] = m.filtered_derivative;
  d.v[row + 2][l] = m.last_error;
  d.v[row + 3][l] = m.primed ? 1.0 : 0.0;
}
template <class Block>
PidMemory GetPid(const Block& d, int row, int l) {
  return {d.v[row][l], d.v[row + 1][l], d.v[row + 2][l], d.v[row + 3][l] == 1.0};
}

/// The flight condition's fields in the rows' order (kCond0 ..).
std::array<double*, 13> ConditionFields(FlightCondition& f) {
  return {&f.speed_mps,      &f.alpha_rad,      &f.theta_rad,  &f.gamma_rad, &f.phi_rad,
          &f.psi_rad,        &f.beta_rad,       &f.course_rad, &f.cos_gamma, &f.vel_ned_mps[0],
          &f.vel_ned_mps[1], &f.vel_ned_mps[2], &f.altitude_m};
}

/// The loop's state and memories and the formation control's memory, at Bind.
void GatherLoop(const AircraftLane& a, int l, LaneData& d) {
  const ApfControlMemory f = a.formation_memory ? *a.formation_memory : ApfControlMemory{};
  PutPid(f.lateral, lane::kApfMem0, l, d);
  PutPid(f.forward, lane::kApfMem0 + 4, l, d);
  PutPid(f.height, lane::kApfMem0 + 8, l, d);
  d.v[lane::kFramePsi][l] = a.frame ? 1.0 : 0.0;
  d.v[lane::kFrameAttitude][l] = a.frame && a.frame_attitude ? 1.0 : 0.0;
  AircraftLoop& c = *a.loop;
  auto put = [&](int row, double v) { d.v[row][l] = v; };
  for (int i = 0; i < 4; ++i) put(lane::kLon0 + i, c.x.lon[i]);
  for (int i = 0; i < 5; ++i) put(lane::kLat0 + i, c.x.lat[i]);
  for (int i = 0; i < 3; ++i) put(lane::kPos0 + i, c.x.pos_ned_m[i]);
  const std::array<double*, 13> cond = ConditionFields(c.f);
  for (int i = 0; i < 13; ++i) put(lane::kCond0 + i, *cond[i]);
  PutPid(c.autopilot.altitude, lane::kPidMem0, l, d);
  PutPid(c.autopilot.vertical_speed, lane::kPidMem0 + 4, l, d);
  PutPid(c.autopilot.heading, lane::kPidMem0 + 8, l, d);
  const InnerLoopMemory& in = c.inner;
  const double integ[4] = {in.int_theta, in.int_speed, in.int_beta, in.int_phi};
  for (int i = 0; i < 4; ++i) put(lane::kInteg0 + i, integ[i]);
}

/// The state's rows into `x`.
void ScatterState(const LaneData& d, int l, AircraftState* x) {
  for (int i = 0; i < 4; ++i) x->lon[i] = d.v[lane::kLon0 + i][l];
  for (int i = 0; i < 5; ++i) x->lat[i] = d.v[lane::kLat0 + i][l];
  for (int i = 0; i < 3; ++i) x->pos_ned_m[i] = d.v[lane::kPos0 + i][l];
}

/// What the stage writes back at traced steps and at Sync only: the autopilot output, the
/// command, the whole condition.
void ScatterOutputs(const LaneData& d, int l, const AircraftLane& a) {
  auto get = [&](int row) { return d.v[row][l]; };
  AircraftLoop& c = *a.loop;
  c.ap = {get(lane::kAp0), get(lane::kAp0 + 1), get(lane::kAp0 + 2), get(lane::kAp0 + 3)};
  c.u = {get(lane::kU0), get(lane::kU0 + 1), get(lane::kU0 + 2), get(lane::kU0 + 3)};
  const std::array<double*, 13> cond = ConditionFields(c.f);
  for (int i = 0; i < 13; ++i) *cond[i] = get(lane::kCond0 + i);
}

/// What the rest of the step reads: the metrics, the state, the condition's kinematics and
/// angles (and, with `outputs`, ScatterOutputs).
void ScatterStep(const LaneData& d, int l, bool advance, bool outputs, const AircraftLane& a) {
  auto get = [&](int row) { return d.v[row][l]; };
  AircraftLoop& c = *a.loop;
  AircraftStepMetrics& m = *a.metrics;
  m.bank_rad = get(lane::kOutBank);
  m.load_factor = get(lane::kOutLoad);
  m.saturated = get(lane::kOutSaturated) == 1.0;
  m.inside = !advance || get(lane::kOutInside) == 1.0;
  if (advance && a.kinematics) {
    // Sense's: the state's position, the condition's speed and angles, the ground velocity.
    Kinematics& k = *a.kinematics;
    for (int i = 0; i < 3; ++i) k.pos_ned_m[i] = get(lane::kPos0 + i);
    for (int i = 0; i < 3; ++i)
      k.vel_ned_mps[i] = get(lane::kCond0 + 9 + i) + get(lane::kDrift0 + i);
    k.speed_mps = get(lane::kCond0);
    k.psi_rad = get(lane::kCond0 + 5);
    k.theta_rad = get(lane::kCond0 + 2);
    k.phi_rad = get(lane::kCond0 + 4);
  }
  if (advance && a.frame) {
    for (int i = 0; i < (a.frame_attitude ? 6 : 2); ++i) a.frame[i] = get(lane::kFrame0 + i);
  }
  if (advance && (!a.kinematics || a.full_state || !m.inside)) {
    ScatterState(d, l, &c.x);
    // What Kinematics and the next step's trace sample take: speed, alpha, theta, phi, psi,
    // beta, the velocity (not gamma, the course, cos gamma, the altitude).
    const std::array<double*, 13> cond = ConditionFields(c.f);
    for (int i : {0, 1, 2, 4, 5, 6, 9, 10, 11}) *cond[i] = get(lane::kCond0 + i);
  }
  // Without an advance the condition rows still hold the state's: the same values.
  if (!outputs) return;
  ScatterOutputs(d, l, a);
  // The formation control's targets, for the trace only: nothing else reads them, and a Sync
  // must not write this step's over targets that the run has set since.
  if (a.formation) {
    AutopilotTargets& t = *a.targets;
    t.hold_altitude = get(lane::kTarget0) == 1.0;
    t.altitude_m = get(lane::kTarget0 + 1);
    t.vertical_speed_mps = get(lane::kTarget0 + 2);
    t.heading_rad = get(lane::kTarget0 + 3);
    t.sideslip_rad = get(lane::kTarget0 + 4);
    t.speed_mps = get(lane::kTarget0 + 5);
  }
}

/// What the stage keeps or did not write back at each step (Sync): the memories, the state and
/// ScatterOutputs.
void ScatterHeld(const LaneData& d, int l, const AircraftLane& a) {
  if (a.formation_memory) {
    *a.formation_memory = {GetPid(d, lane::kApfMem0, l), GetPid(d, lane::kApfMem0 + 4, l),
                           GetPid(d, lane::kApfMem0 + 8, l)};
  }
  AircraftLoop& c = *a.loop;
  c.autopilot = {GetPid(d, lane::kPidMem0, l), GetPid(d, lane::kPidMem0 + 4, l),
                 GetPid(d, lane::kPidMem0 + 8, l)};
  c.inner = {d.v[lane::kInteg0][l], d.v[lane::kInteg0 + 1][l], d.v[lane::kInteg0 + 2][l],
             d.v[lane::kInteg0 + 3][l]};
  ScatterState(d, l, &c.x);
  ScatterOutputs(d, l, a);
}

/// f(first, count) for each block of up to kMaxLanes of n lanes.
template <class F>
void InBlocks(std::size_t n, F&& f) {
  for (std::size_t first = 0; first < n; first += lane::kMaxLanes) {
    f(first, static_cast<int>(std::min<std::size_t>(lane::kMaxLanes, n - first)));
  }
}

/// The constants an aircraft stage holds for aircraft of `s` on `plant`.
lane::StageConstants ConstantsOf(const ScenarioSpec& s, const PreparedPlant& plant) {
  lane::StageConstants c{};
  c.plant = laws::MakePlant(s.airframe, &plant.discrete, &plant.gains);
  c.dt_s = s.dt_s;
  c.envelope_speed_mps = s.envelope.speed_deviation_mps;
  c.envelope_alpha_rad = s.envelope.alpha_deviation_rad;
  c.envelope_bank_rad = s.envelope.bank_rad;
  c.envelope_pitch_rad = s.envelope.pitch_deviation_rad;
  PutGains(s.apf.control.lateral, s.dt_s, c.apf_gains[0]);
  PutGains(s.apf.control.forward, s.dt_s, c.apf_gains[1]);
  PutGains(s.apf.control.height, s.dt_s, c.apf_gains[2]);
  c.apf_planar = s.apf.planar ? 1.0 : 0.0;
  return c;
}

/// The kernels of one SIMD path.
struct Kernels {
  void (*aircraft)(const lane::StageConstants&, LaneData&, int, bool);
  void (*pilot)(lane::PilotData&, int);
  RandomStream::BoxMuller box_muller;
  void (*near)(const lane::NearData&);
};

/// RandomStream::BoxMuller through `kernel`'s lanes.
template <void (*kernel)(lane::NormalData&, int)>
void BoxMullerIn(const double* u_open, const double* u, double* r_cos, double* r_sin, int pairs) {
  static_assert(RandomStream::kPairsPerCall <= lane::kMaxLanes);
  lane::NormalData d{};
  std::copy(u_open, u_open + pairs, d.v[lane::kNormalUOpen]);
  std::copy(u, u + pairs, d.v[lane::kNormalU]);
  kernel(d, pairs);
  std::copy(d.v[lane::kNormalCos], d.v[lane::kNormalCos] + pairs, r_cos);
  std::copy(d.v[lane::kNormalSin], d.v[lane::kNormalSin] + pairs, r_sin);
}

/// Throws std::invalid_argument when this CPU cannot run `p`.
const Kernels& KernelsOf(SimdPath p) {
  static constexpr Kernels kByPath[] = {
      // by SimdPath
      {lane::StepLanesScalar, lane::PilotLanesScalar, BoxMullerIn<lane::NormalLanesScalar>,
       lane::NearLanesScalar},
      {lane::StepLanesSse2, lane::PilotLanesSse2, BoxMullerIn<lane::NormalLanesSse2>,
       lane::NearLanesSse2},
      {lane::StepLanesAvx2, lane::PilotLanesAvx2, BoxMullerIn<lane::NormalLanesAvx2>,
       lane::NearLanesAvx2},
      {lane::StepLanesAvx512, lane::PilotLanesAvx512, BoxMullerIn<lane::NormalLanesAvx512>,
       lane::NearLanesAvx512}};
  CheckSimdPath(p);
  return kByPath[static_cast<int>(p)];
}

}  // namespace

struct AircraftStage::Impl {
  lane::StageConstants constants;
  std::vector<LaneData> blocks;  // lanes l of block b: aircraft b * kMaxLanes + l
  std::span<const AircraftLane> lanes;
  decltype(Kernels::aircraft) kernel;
};

AircraftStage::AircraftStage(const ScenarioSpec& s, const PreparedPlant& plant, SimdPath path)
    : impl_(std::make_unique<Impl>()), path_(path) {
  impl_->kernel = KernelsOf(path).aircraft;
  impl_->constants = ConstantsOf(s, plant);
}

AircraftStage::~AircraftStage() = default;

bool AircraftStage::Shares(const ScenarioSpec& s, const PreparedPlant& plant) const {
  const lane::StageConstants other = ConstantsOf(s, plant);
  // All doubles (lane::StageConstants), so bytes are the values' bits.
  return std::memcmp(&impl_->constants, &other, sizeof other) == 0;
}

void AircraftStage::Bind(std::span<AircraftLane> lanes) {
  Impl& m = *impl_;
  m.lanes = lanes;
  const std::size_t n = lanes.size();
  std::vector<LaneData> old = std::move(m.blocks);
  m.blocks.assign((n + lane::kMaxLanes - 1) / lane::kMaxLanes, LaneData{});
  // Whether a column lies in the blocks of before (std::less: a total order on any pointers).
  auto held = [&](const double* c) {
    if (!c || old.empty()) return false;
    const double* first = old.front().v[0];
    const double* end = first + old.size() * lane::kRows * lane::kMaxLanes;
    return !std::less<const double*>()(c, first) && std::less<const double*>()(c, end);
  };
  for (std::size_t i = 0; i < n; ++i) {
    AircraftLane& a = lanes[i];
    const int l = static_cast<int>(i % lane::kMaxLanes);
    LaneData& d = m.blocks[i / lane::kMaxLanes];
    const double* was = a.column;
    a.column = &d.v[0][l];
    GatherLoop(a, l, d);
    a.dt_s = m.constants.dt_s;
    if (a.autopilot) a.PutGains(*a.autopilot);
    a.SetLoadFloor(a.load_floor ? *a.load_floor : 0.0);
    // A rebinding: the inputs its owner set for the next Step, from its column of before.
    if (held(was)) {
      for (int r = lane::kTarget0; r < lane::kApfMem0; ++r) {
        a.Put(r, was[r * lane::kMaxLanes]);
      }
    }
  }
  // A last block's unused lanes never need the load factor's hypot.
  for (std::size_t i = n; i % lane::kMaxLanes != 0; ++i) {
    m.blocks.back().v[lane::kLoadFloor][i % lane::kMaxLanes] =
        std::numeric_limits<double>::infinity();
  }
}

void AircraftStage::Step(bool advance, bool outputs) {
  Impl& m = *impl_;
  InBlocks(m.lanes.size(), [&](std::size_t first, int count) {
    LaneData& d = m.blocks[first / lane::kMaxLanes];
    m.kernel(m.constants, d, count, advance);
    for (int l = 0; l < count; ++l) ScatterStep(d, l, advance, outputs, m.lanes[first + l]);
  });
}

void AircraftStage::Sync() {
  Impl& m = *impl_;
  for (std::size_t i = 0; i < m.lanes.size(); ++i) {
    ScatterHeld(m.blocks[i / lane::kMaxLanes], static_cast<int>(i % lane::kMaxLanes), m.lanes[i]);
  }
}

RandomStream::BoxMuller BoxMullerOf(SimdPath path) { return KernelsOf(path).box_muller; }

static_assert(NearStage::kRuns == lane::kMaxLanes);

void NearStage::Bind(int aircraft, std::span<const std::pair<int, int>> pairs, int zones) {
  aircraft_ = aircraft;
  zones_ = zones;
  pair_a_.clear();
  pair_b_.clear();
  for (const auto& [a, b] : pairs) {
    pair_a_.push_back(a);
    pair_b_.push_back(b);
  }
  const std::size_t checks = pairs.size() + static_cast<std::size_t>(zones) * aircraft;
  for (std::vector<Row>* rows : {&unchanged_sq_, &least_, &when_, &inside_})
    rows->assign(checks, Row{});
  zone_.assign(5 * static_cast<std::size_t>(std::max(zones, 1)), Row{});
  zone_least_.assign(3 * static_cast<std::size_t>(std::max(zones, 1)), Row{});
}

void NearStage::Run(const AircraftStage& stage, double t, double dt, bool interval) {
  const lane::NearData d{stage.impl_->blocks.data(),
                         pair_a_.data(),
                         pair_b_.data(),
                         static_cast<int>(pair_a_.size()),
                         zones_,
                         aircraft_,
                         t,
                         dt,
                         interval,
                         sep_.v,
                         zone_[0].v,
                         unchanged_sq_[0].v,
                         least_[0].v,
                         when_[0].v,
                         inside_[0].v,
                         zone_least_[0].v,
                         look_};
  KernelsOf(stage.path()).near(d);
}

struct PilotStage::Impl {
  decltype(Kernels::pilot) kernel;
  lane::PilotData data{};
};

PilotStage::PilotStage(SimdPath path) : impl_(std::make_unique<Impl>()) {
  impl_->kernel = KernelsOf(path).pilot;
}

PilotStage::~PilotStage() = default;

void PilotStage::Step(std::span<const PilotLane> lanes) {
  lane::PilotData& d = impl_->data;
  InBlocks(lanes.size(), [&](std::size_t first, int count) {
    for (int l = 0; l < count; ++l) {
      const laws::PilotInput<double>& in = lanes[first + l].in;
      const double row[lane::kPilotOut] = {
          in.route ? 1.0 : 0.0, in.track ? 1.0 : 0.0, in.leg_course,   in.cross_track,
          in.capture_distance,  in.max_intercept,     in.track_course, in.wind[0],
          in.wind[1],           in.airspeed,          in.psi};
      for (int r = 0; r < lane::kPilotOut; ++r) d.v[r][l] = row[r];
    }
    impl_->kernel(d, count);
    for (int l = 0; l < count; ++l) *lanes[first + l].heading_rad = d.v[lane::kPilotOut][l];
  });
}

AircraftStepMetrics StepAircraft(const ScenarioSpec& s, const PreparedPlant& plant,
                                 const AutopilotGains& autopilot, const AutopilotTargets& targets,
                                 double bank_offset_rad, const Vec3& drift_ned_mps, bool advance,
                                 AircraftLoop* a) {
  AircraftStage stage(s, plant, SimdPath::kScalar);
  AircraftStepMetrics m;
  AircraftLane one;
  one.loop = a;
  one.metrics = &m;
  one.autopilot = &autopilot;
  stage.Bind({&one, 1});
  one.SetTargets(targets, bank_offset_rad);
  one.SetDrift(drift_ned_mps);
  stage.Step(advance);
  stage.Sync();
  return m;
}

}  // namespace wingman
