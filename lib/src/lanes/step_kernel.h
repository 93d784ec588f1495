#pragma once
/// Private to wingman_core: the aircraft stage's kernel, one source for every path. The stage
/// keeps its aircraft in LaneData blocks (structure of arrays, one column per lane; their
/// owners write the inputs in place, aircraft_stage.h), the kernel steps W lanes at a time
/// with the laws of step_laws.h over the lane type of its path, and the stage scatters what
/// the rest of the step reads (aircraft_step.cpp). No Eigen here (step_laws.h).

#include <bit>
#include <cstdint>
#include <limits>
#include <utility>

#include "lanes/step_laws.h"

namespace wingman::lane {

inline constexpr int kMaxLanes = 8;  ///< the widest path: AVX-512, 8 doubles

/// The rows of a LaneData block: one lane's inputs, state and outputs.
enum Row : int {
  kLon0 = 0,                // state: lon[4], lat[5], pos[3]
  kLat0 = kLon0 + 4,        //
  kPos0 = kLat0 + 5,        //
  kCond0 = kPos0 + 3,       // condition: speed .. course, cos_gamma, vel[3], altitude (13)
  kPidMem0 = kCond0 + 13,   // altitude, vertical speed, heading: integral, filtered, last, primed
  kInteg0 = kPidMem0 + 12,  // inner-loop integrators: theta, speed, beta, phi
  kAp0 = kInteg0 + 4,       // the autopilot output: theta, phi, beta, speed
  kU0 = kAp0 + 4,           // the saturated command: elevator, throttle, aileron, rudder
  kGain0 = kU0 + 4,  // altitude, vertical speed, heading PIDs (6 each: laws::Pid), speed limit
  kTarget0 = kGain0 + 19,  // hold_altitude, altitude, vertical speed, heading, sideslip, speed
  kBankOffset = kTarget0 + 6,
  kDrift0 = kBankOffset + 1,  // NED wind drift over the step
  kApfOn = kDrift0 + 3,       // mask: the formation control makes the targets and bank offset
  kApfIn0,                    // its inputs: the follower's ground velocity (north, east), the
                              // leader's velocity (north, east), heading, speed, vertical
                              // speed and down; the slot's height; the commands (forward,
                              // lateral, up)
  kApfMem0 = kApfIn0 + 12,    // lateral, forward, height: integral, filtered, last, primed
  kOutBank = kApfMem0 + 12,   // outputs: |phi|, load factor, saturated, inside the envelope
  kOutLoad,
  kOutSaturated,
  kOutInside,
  kFramePsi,       // masks: the leader frame's sines and cosines of psi, and of theta and phi
  kFrameAttitude,  //
  kFrame0,         // sin psi, cos psi, sin theta, cos theta, sin phi, cos phi at t + dt
  kLoadFloor = kFrame0 + 6,  // the load factor to beat (AircraftLane::load_floor), 0: none
  kRows
};

struct alignas(64) LaneData {
  double v[kRows][kMaxLanes];
};

/// What every lane of a block shares: one scenario's plant, step, envelope and formation
/// control gains. Doubles only (AircraftStage::Shares compares the bytes).
struct StageConstants {
  laws::Plant plant;
  double dt_s;
  double envelope_speed_mps, envelope_alpha_rad, envelope_bank_rad, envelope_pitch_rad;
  double apf_gains[3][6];  ///< lateral, forward, height: kp, ki, kd, filter gain, min, max
  double apf_planar;       ///< 1: the 2D form (height PID)
};

#define WINGMAN_HOT [[gnu::always_inline]] inline

template <class V, class Block>
WINGMAN_HOT V Load(const Block& d, int row, int lane0) {
  if constexpr (Traits<V>::kWidth == 1) {
    return d.v[row][lane0];
  } else {
    return V::load_aligned(&d.v[row][lane0]);
  }
}
template <class V, class Block>
WINGMAN_HOT void Store(Block& d, int row, int lane0, const V& x) {
  if constexpr (Traits<V>::kWidth == 1) {
    d.v[row][lane0] = x;
  } else {
    x.store_aligned(&d.v[row][lane0]);
  }
}
template <class V, class Block>
WINGMAN_HOT Mask<V> LoadMask(const Block& d, int row, int lane0) {
  return Load<V>(d, row, lane0) == V(1.0);
}
template <class V, class Block>
WINGMAN_HOT void StoreMask(Block& d, int row, int lane0, const Mask<V>& m) {
  Store<V>(d, row, lane0, Select(m, V(1.0), V(0.0)));
}

/// A PID's memory in four rows from `row`: integral, filtered derivative, last error, primed.
template <class V, class Block>
WINGMAN_HOT laws::PidMem<V> LoadPidMem(const Block& d, int row, int l) {
  return {Load<V>(d, row, l), Load<V>(d, row + 1, l), Load<V>(d, row + 2, l),
          LoadMask<V>(d, row + 3, l)};
}
template <class V, class Block>
WINGMAN_HOT void StorePidMem(Block& d, int row, int l, const laws::PidMem<V>& m) {
  Store<V>(d, row, l, m.integral);
  Store<V>(d, row + 1, l, m.filtered_derivative);
  Store<V>(d, row + 2, l, m.last_error);
  StoreMask<V>(d, row + 3, l, m.primed);
}

/// UpdateApfControl (formation.h) in the lanes of `on`, from the follower's heading and height
/// at t (`psi`, `down`) and the inputs of its rows: the targets' heading, speed and vertical
/// speed and the bank offset, stored in their rows (the other target rows hold what the
/// formation control leaves: no altitude hold, no sideslip), and the advanced memory. The
/// other lanes keep theirs. Called first in the step, before the rows it writes are read, so
/// that little is live across its sine and cosine (SLEEF's calls clobber every vector
/// register).
template <class V>
WINGMAN_HOT void FormationControl(const StageConstants& c, LaneData& d, int l, const Mask<V>& on,
                                  const V& psi, const V& down) {
  V sin_psi, cos_psi;
  SinCos(psi, &sin_psi, &cos_psi);  // first: nothing else is live yet
  laws::ApfControlInput<V> in;
  V* rows[12] = {&in.follower_vel[0],       &in.follower_vel[1], &in.leader_vel[0],
                 &in.leader_vel[1],         &in.leader_heading,  &in.leader_speed,
                 &in.leader_vertical_speed, &in.leader_down,     &in.slot_height,
                 &in.cmd_forward,           &in.cmd_lateral,     &in.cmd_up};
  for (int i = 0; i < 12; ++i) *rows[i] = Load<V>(d, kApfIn0 + i, l);
  in.follower_psi = psi;
  in.follower_down = down;
  laws::Pid<V> gains[3];
  laws::PidMem<V> mem[3];
  for (int k = 0; k < 3; ++k) {
    const double* g = c.apf_gains[k];
    gains[k] = {V(g[0]), V(g[1]), V(g[2]), V(g[3]), V(g[4]), V(g[5])};
    mem[k] = LoadPidMem<V>(d, kApfMem0 + 4 * k, l);
  }
  laws::ApfControlOutput<V> out;
  laws::ApfControl(gains, c.apf_planar == 1.0, V(c.dt_s), in, cos_psi, sin_psi, mem, &out);
  for (int k = 0; k < 3; ++k) {
    const int row = kApfMem0 + 4 * k;
    const laws::PidMem<V>& m = mem[k];
    const V now[4] = {m.integral, m.filtered_derivative, m.last_error,
                      Select(m.primed, V(1.0), V(0.0))};
    for (int i = 0; i < 4; ++i) Store<V>(d, row + i, l, Select(on, now[i], Load<V>(d, row + i, l)));
  }
  const std::pair<int, V> put[4] = {{kTarget0 + 2, out.vertical_speed},
                                    {kTarget0 + 3, out.heading},
                                    {kTarget0 + 5, out.speed},
                                    {kBankOffset, out.bank_offset}};
  for (const auto& [row, v] : put) Store<V>(d, row, l, Select(on, v, Load<V>(d, row, l)));
}

/// StepBlock's per-step metrics at t: the bank, saturation and the normal load factor under
/// the command `u`; with the hypot called, `x`, `f`'s velocity and `u` are reloaded after it.
template <class V>
WINGMAN_HOT void LoadFactorBlock(const StageConstants& c, LaneData& d, int l,
                                 const Mask<V>& saturated, laws::State<V>* state,
                                 laws::Condition<V>* condition, laws::Command<V>* command) {
  const laws::Plant& p = c.plant;
  laws::State<V>& x = *state;
  laws::Condition<V>& f = *condition;
  laws::Command<V>& u = *command;
  // Per-step metrics at t: the bank and the normal load factor under the command.
  Store<V>(d, kOutBank, l, Abs(f.phi));
  StoreMask<V>(d, kOutSaturated, l, saturated);
  V lon_dot[4], lat_dot[5];
  laws::Derivatives(p, x, u, lon_dot, lat_dot);
  const V gamma_dot = lon_dot[3] - lon_dot[1];  // theta_dot - alpha_dot
  const V chi_dot = lat_dot[4] + lat_dot[0];    // r + beta_dot
  const V g0(laws::kGravity);
  const V cg = f.cos_gamma;
  const V across = f.speed * chi_dot * cg, up = f.speed * gamma_dot + g0 * cg;
  // Surely below the floor: the squared sum (a few ulps off the exact one, as Hypot is) under
  // the floor's square by a relative 1e-9. Such a lane reports NaN whatever its neighbours, and
  // a block of such lanes skips the hypot.
  const V floor_g = Load<V>(d, kLoadFloor, l) * g0;
  const Mask<V> below =
      V(0.0) < floor_g && across * across + up * up < floor_g * floor_g * V(1.0 - 1e-9);
  const V none(std::numeric_limits<double>::quiet_NaN());
  if (All(below)) {
    Store<V>(d, kOutLoad, l, none);
  } else {
    // The state and the command the advance takes are reloaded after the hypot's call, not
    // kept live across it.
    Store<V>(d, kOutLoad, l, Select(below, none, Hypot(across, up) / g0));
    for (int i = 0; i < 4; ++i) x.lon[i] = Load<V>(d, kLon0 + i, l);
    for (int i = 0; i < 5; ++i) x.lat[i] = Load<V>(d, kLat0 + i, l);
    for (int i = 0; i < 3; ++i) x.pos[i] = Load<V>(d, kPos0 + i, l);
    for (int i = 0; i < 3; ++i) f.vel[i] = Load<V>(d, kCond0 + 9 + i, l);
    for (int i = 0; i < 4; ++i) u.u[i] = Load<V>(d, kU0 + i, l);
  }
}

/// StepBlock's advance to t + dt from the state `x` and condition `f` at t under `u`.
template <class V>
WINGMAN_HOT void AdvanceBlock(const StageConstants& c, LaneData& d, int l,
                              const laws::Command<V>& u, laws::State<V>* state,
                              laws::Condition<V>* condition) {
  const laws::Plant& p = c.plant;
  const V dt(c.dt_s);
  laws::State<V>& x = *state;
  laws::Condition<V>& f = *condition;
  V* fv[13] = {&f.speed,  &f.alpha,     &f.theta,  &f.gamma,  &f.phi,    &f.psi,     &f.beta,
               &f.course, &f.cos_gamma, &f.vel[0], &f.vel[1], &f.vel[2], &f.altitude};

  // Advance to t + dt (laws::AdvanceAirframe's parts: the ZOH step, the condition, navigation;
  // the new state and angles stored before the condition's sincos and reloaded after, the
  // position and velocity at t read from their rows after), drift with the wind, check the
  // envelope.
  {
    const laws::State<V> s0 = x;
    laws::ZohStep(p, s0, u, &x);
  }
  laws::ConditionAngles(p, x, &f);
  for (int i = 0; i < 4; ++i) Store<V>(d, kLon0 + i, l, x.lon[i]);
  for (int i = 0; i < 5; ++i) Store<V>(d, kLat0 + i, l, x.lat[i]);
  for (int i = 0; i < 8; ++i) Store<V>(d, kCond0 + i, l, *fv[i]);  // speed .. course
  V sin_g, cos_g, sin_c, cos_c;
  SinCos(f.gamma, &sin_g, &cos_g);
  SinCos(f.course, &sin_c, &cos_c);
  f.speed = Load<V>(d, kCond0, l);
  laws::ConditionVelocity(sin_g, cos_g, sin_c, cos_c, &f);
  {
    V pos0[3], v0[3];
    for (int i = 0; i < 3; ++i) pos0[i] = Load<V>(d, kPos0 + i, l);
    for (int i = 0; i < 3; ++i) v0[i] = Load<V>(d, kCond0 + 9 + i, l);
    laws::Navigate(p, pos0, v0, f.vel, x.pos);
  }
  for (int i = 0; i < 4; ++i) x.lon[i] = Load<V>(d, kLon0 + i, l);
  for (int i = 0; i < 5; ++i) x.lat[i] = Load<V>(d, kLat0 + i, l);
  for (int i = 0; i < 3; ++i) x.pos[i] = x.pos[i] + dt * Load<V>(d, kDrift0 + i, l);
  f.altitude = Neg(x.pos[2]);
  Mask<V> inside(true);
  for (int i = 0; i < 4; ++i) inside = inside && Finite(x.lon[i]);
  for (int i = 0; i < 5; ++i) inside = inside && Finite(x.lat[i]);
  for (int i = 0; i < 3; ++i) inside = inside && Finite(x.pos[i]);
  inside = inside && Abs(x.lon[0]) <= V(c.envelope_speed_mps) &&
           Abs(x.lon[1]) <= V(c.envelope_alpha_rad) && Abs(x.lat[3]) <= V(c.envelope_bank_rad) &&
           Abs(x.lon[3]) <= V(c.envelope_pitch_rad);
  StoreMask<V>(d, kOutInside, l, inside);
  for (int i = 0; i < 3; ++i) Store<V>(d, kPos0 + i, l, x.pos[i]);
  for (int i = 8; i < 13; ++i) Store<V>(d, kCond0 + i, l, *fv[i]);  // cos gamma .. altitude
}

/// StepBlock's last part: the leader frame's sines and cosines at t + dt, in the lanes that
/// want them (leaders).
template <class V>
WINGMAN_HOT void LeaderFrameBlock(LaneData& d, int l) {
  if (Any(LoadMask<V>(d, kFramePsi, l))) {
    V sn, cs;
    SinCos(Load<V>(d, kCond0 + 5, l), &sn, &cs);
    Store<V>(d, kFrame0, l, sn);
    Store<V>(d, kFrame0 + 1, l, cs);
    if (Any(LoadMask<V>(d, kFrameAttitude, l))) {
      SinCos(Load<V>(d, kCond0 + 2, l), &sn, &cs);
      Store<V>(d, kFrame0 + 2, l, sn);
      Store<V>(d, kFrame0 + 3, l, cs);
      SinCos(Load<V>(d, kCond0 + 4, l), &sn, &cs);
      Store<V>(d, kFrame0 + 4, l, sn);
      Store<V>(d, kFrame0 + 5, l, cs);
    }
  }
}

/// One aircraft-step of lanes lane0 .. lane0 + W - 1 (StepAircraft, sim.h): the autopilots,
/// the LQR inner loops and the per-step metrics from the state at t; then, when `advance`,
/// the ZOH step with navigation, the drift and the envelope check. Rows are loaded after and
/// stored before the transcendental calls where the order allows, so that few values are
/// spilled around them; the operations and their order are the laws'.
template <class V>
WINGMAN_HOT void StepBlock(const StageConstants& c, LaneData& d, int l, bool advance) {
  const laws::Plant& p = c.plant;
  const V dt(c.dt_s);
  // Guidance's formation control, for the APF followers in formation: their targets.
  const Mask<V> formation = LoadMask<V>(d, kApfOn, l);
  if (Any(formation)) {
    FormationControl<V>(c, d, l, formation, Load<V>(d, kCond0 + 5, l), Load<V>(d, kPos0 + 2, l));
  }

  laws::State<V> x;
  for (int i = 0; i < 4; ++i) x.lon[i] = Load<V>(d, kLon0 + i, l);
  for (int i = 0; i < 5; ++i) x.lat[i] = Load<V>(d, kLat0 + i, l);
  for (int i = 0; i < 3; ++i) x.pos[i] = Load<V>(d, kPos0 + i, l);
  laws::Condition<V> f;
  V* fv[13] = {&f.speed,  &f.alpha,     &f.theta,  &f.gamma,  &f.phi,    &f.psi,     &f.beta,
               &f.course, &f.cos_gamma, &f.vel[0], &f.vel[1], &f.vel[2], &f.altitude};
  for (int i = 0; i < 13; ++i) *fv[i] = Load<V>(d, kCond0 + i, l);
  laws::PidMem<V> mem[3];
  laws::Pid<V> gains[3];
  for (int k = 0; k < 3; ++k) {
    mem[k] = LoadPidMem<V>(d, kPidMem0 + 4 * k, l);
    const int g = kGain0 + 6 * k;
    gains[k] = {Load<V>(d, g, l),     Load<V>(d, g + 1, l), Load<V>(d, g + 2, l),
                Load<V>(d, g + 3, l), Load<V>(d, g + 4, l), Load<V>(d, g + 5, l)};
  }
  const V speed_limit = Load<V>(d, kGain0 + 18, l);
  const laws::Targets<V> t{LoadMask<V>(d, kTarget0, l), Load<V>(d, kTarget0 + 1, l),
                           Load<V>(d, kTarget0 + 2, l), Load<V>(d, kTarget0 + 3, l),
                           Load<V>(d, kTarget0 + 4, l), Load<V>(d, kTarget0 + 5, l)};
  const V bank_offset = Load<V>(d, kBankOffset, l);
  V integ[4];
  for (int i = 0; i < 4; ++i) integ[i] = Load<V>(d, kInteg0 + i, l);

  // Controls from the state at t.
  laws::ApOutput<V> ap;
  laws::StepAutopilot(p, gains, speed_limit, mem, x, f, t, dt, bank_offset, &ap);
  laws::Command<V> u;
  const Mask<V> saturated = laws::StepInnerLoops(p, integ, x, ap, dt, &u);
  for (int k = 0; k < 3; ++k) StorePidMem<V>(d, kPidMem0 + 4 * k, l, mem[k]);
  for (int i = 0; i < 4; ++i) Store<V>(d, kInteg0 + i, l, integ[i]);
  const V apv[4] = {ap.theta, ap.phi, ap.beta, ap.speed};
  for (int i = 0; i < 4; ++i) Store<V>(d, kAp0 + i, l, apv[i]);
  for (int i = 0; i < 4; ++i) Store<V>(d, kU0 + i, l, u.u[i]);

  LoadFactorBlock<V>(c, d, l, saturated, &x, &f, &u);
  if (!advance) return;
  AdvanceBlock<V>(c, d, l, u, &x, &f);
  LeaderFrameBlock<V>(d, l);
}

/// Steps lanes 0 .. count - 1 of `d`, W at a time (a last, partial block steps lanes past
/// `count` too: their results are not read).
template <class V>
inline void StepLanes(const StageConstants& c, LaneData& d, int count, bool advance) {
  constexpr int w = Traits<V>::kWidth;
  for (int l = 0; l < count; l += w) StepBlock<V>(c, d, l, advance);
}

// ---- the leader's pilot, W runs' leaders at a time ----------------------------------------
enum PilotRow : int {
  kPilotRoute = 0,  // masks: route, track
  kPilotTrack,
  kPilotLegCourse,
  kPilotCrossTrack,
  kPilotCapture,
  kPilotMaxIntercept,
  kPilotTrackCourse,
  kPilotWind0,  // north, east
  kPilotAirspeed = kPilotWind0 + 2,
  kPilotPsi,
  kPilotOut,  // the heading target
  kPilotRows
};

struct alignas(64) PilotData {
  double v[kPilotRows][kMaxLanes];
};

/// laws::PilotHeading for lanes l .. l + W - 1 of `d`.
template <class V>
WINGMAN_HOT void PilotBlock(PilotData& d, int l) {
  laws::PilotInput<V> in;
  in.route = LoadMask<V>(d, kPilotRoute, l);
  in.track = LoadMask<V>(d, kPilotTrack, l);
  in.leg_course = Load<V>(d, kPilotLegCourse, l);
  in.cross_track = Load<V>(d, kPilotCrossTrack, l);
  in.capture_distance = Load<V>(d, kPilotCapture, l);
  in.max_intercept = Load<V>(d, kPilotMaxIntercept, l);
  in.track_course = Load<V>(d, kPilotTrackCourse, l);
  in.wind[0] = Load<V>(d, kPilotWind0, l);
  in.wind[1] = Load<V>(d, kPilotWind0 + 1, l);
  in.airspeed = Load<V>(d, kPilotAirspeed, l);
  in.psi = Load<V>(d, kPilotPsi, l);
  Store<V>(d, kPilotOut, l, laws::PilotHeading(in));
}

template <class V>
inline void PilotLanes(PilotData& d, int count) {
  constexpr int w = Traits<V>::kWidth;
  for (int l = 0; l < count; l += w) PilotBlock<V>(d, l);
}

// ---- Box-Muller's transcendental part, W pairs at a time (RandomStream::Normals) ----------
enum NormalRow : int { kNormalUOpen = 0, kNormalU, kNormalCos, kNormalSin, kNormalRows };

struct alignas(64) NormalData {
  double v[kNormalRows][kMaxLanes];
};

/// RandomStream::BoxMullerScalar's operations for lanes 0 .. count - 1 of `d`.
template <class V>
inline void NormalLanes(NormalData& d, int count) {
  constexpr int w = Traits<V>::kWidth;
  for (int l = 0; l < count; l += w) {
    const V r = Sqrt(V(-2.0) * Log(Load<V>(d, kNormalUOpen, l)));
    const V a = V(2.0 * 3.14159265358979323846) * Load<V>(d, kNormalU, l);
    V sn, cs;
    SinCos(a, &sn, &cs);
    Store<V>(d, kNormalCos, l, r * cs);
    Store<V>(d, kNormalSin, l, r * sn);
  }
}

// ---- the world metrics (NearStage): eight runs' checks at once ---------------------------
struct NearData {
  const LaneData* blocks;  ///< aircraft i of run l: blocks[i], lane l
  const int* pair_a;       ///< pair k: aircraft pair_a[k] and pair_b[k]
  const int* pair_b;
  int pairs, zones, aircraft;
  double t, dt;
  bool interval;       ///< the clearances hold over [t, t + dt)
  const double* sep;   ///< run l's separation limit: sep[l]
  const double* zone;  ///< zone z of run l: north, east, radius, floor, ceiling, [(5 z + j) 8 + l]
  double* unchanged_sq;  ///< check k of run l at [k * 8 + l], read and written: its threshold,
  double* least;         ///< its least distance or clearance,
  double* when;          ///< when it was reached,
  double* inside;        ///< a zone check's time inside
  double* zone_least;    ///< zone z's least over run l's followers, who, when: [(3 z + j) 8 + l]
  std::uint64_t* look;   ///< written: run l's checks to look at, bit k of look[l] for check k
};

template <class V>
WINGMAN_HOT V LoadAt(const double* p) {
  if constexpr (Traits<V>::kWidth == 1) {
    return *p;
  } else {
    return V::load_aligned(p);
  }
}
template <class V>
WINGMAN_HOT void StoreAt(double* p, const V& x) {
  if constexpr (Traits<V>::kWidth == 1) {
    *p = x;
  } else {
    x.store_aligned(p);
  }
}

/// NearStage::Run: every run's pair checks, then zone by zone its aircraft's clearances (each
/// run's order), with the laws of its own WorldMetrics.
template <class V>
inline void NearLanes(const NearData& d) {
  constexpr int w = Traits<V>::kWidth;
  constexpr unsigned kAll = (1u << w) - 1;
  for (int l = 0; l < kMaxLanes; ++l) d.look[l] = 0;
  const V t(d.t), dt(d.dt);
  const Mask<V> interval(d.interval);
  for (int l = 0; l < kMaxLanes; l += w) {
    auto at = [&](double* p, int k) { return p + k * kMaxLanes + l; };
    auto mark = [&](int k, const Mask<V>& look) {
      for (unsigned b = Bits(look) & kAll; b != 0; b &= b - 1) {
        d.look[l + std::countr_zero(b)] |= std::uint64_t{1} << k;
      }
    };
    const V sep = LoadAt<V>(d.sep + l);
    for (int k = 0; k < d.pairs; ++k) {
      const LaneData& a = d.blocks[d.pair_a[k]];
      const LaneData& b = d.blocks[d.pair_b[k]];
      const V dx = Load<V>(a, kPos0, l) - Load<V>(b, kPos0, l);
      const V dy = Load<V>(a, kPos0 + 1, l) - Load<V>(b, kPos0 + 1, l);
      const V dz = Load<V>(a, kPos0 + 2, l) - Load<V>(b, kPos0 + 2, l);
      V least = LoadAt<V>(at(d.least, k)), when = LoadAt<V>(at(d.when, k));
      V unchanged_sq = LoadAt<V>(at(d.unchanged_sq, k));
      mark(k, laws::PairCheck(dx * dx + dy * dy + dz * dz, sep, t, &least, &when, &unchanged_sq));
      StoreAt<V>(at(d.least, k), least);
      StoreAt<V>(at(d.when, k), when);
      StoreAt<V>(at(d.unchanged_sq, k), unchanged_sq);
    }
    for (int z = 0; z < d.zones; ++z) {
      const double* g = d.zone + 5 * z * kMaxLanes + l;
      const laws::ZoneShape<V> shape{LoadAt<V>(g), LoadAt<V>(g + kMaxLanes),
                                     LoadAt<V>(g + 2 * kMaxLanes), LoadAt<V>(g + 3 * kMaxLanes),
                                     LoadAt<V>(g + 4 * kMaxLanes)};
      double* r = d.zone_least + 3 * z * kMaxLanes + l;
      V zl = LoadAt<V>(r), zwho = LoadAt<V>(r + kMaxLanes), zwhen = LoadAt<V>(r + 2 * kMaxLanes);
      for (int i = 0; i < d.aircraft; ++i) {
        const int k = d.pairs + z * d.aircraft + i;
        const V pos[3] = {Load<V>(d.blocks[i], kPos0, l), Load<V>(d.blocks[i], kPos0 + 1, l),
                          Load<V>(d.blocks[i], kPos0 + 2, l)};
        V least = LoadAt<V>(at(d.least, k)), when = LoadAt<V>(at(d.when, k));
        V inside = LoadAt<V>(at(d.inside, k)), unchanged_sq = LoadAt<V>(at(d.unchanged_sq, k));
        V c(0.0);
        Mask<V> near(false);
        mark(k, laws::ZoneCheck(pos, shape, t, dt, interval, &least, &when, &inside, &unchanged_sq,
                                &c, &near));
        StoreAt<V>(at(d.least, k), least);
        StoreAt<V>(at(d.when, k), when);
        StoreAt<V>(at(d.inside, k), inside);
        StoreAt<V>(at(d.unchanged_sq, k), unchanged_sq);
        // The run's metrics are the followers' (the manned leader avoids nothing).
        if (i > 0) laws::LeastOf(near, c, V(static_cast<double>(i)), t, &zl, &zwho, &zwhen);
      }
      StoreAt<V>(r, zl);
      StoreAt<V>(r + kMaxLanes, zwho);
      StoreAt<V>(r + 2 * kMaxLanes, zwhen);
    }
  }
}

#undef WINGMAN_HOT

/// The kernels of the paths (simd.cpp dispatches): scalar in aircraft_step.cpp, the others in
/// lanes_<path>.cpp, each built for its own target.
void StepLanesScalar(const StageConstants& c, LaneData& d, int count, bool advance);
void StepLanesSse2(const StageConstants& c, LaneData& d, int count, bool advance);
void StepLanesAvx2(const StageConstants& c, LaneData& d, int count, bool advance);
void StepLanesAvx512(const StageConstants& c, LaneData& d, int count, bool advance);
void PilotLanesScalar(PilotData& d, int count);
void PilotLanesSse2(PilotData& d, int count);
void PilotLanesAvx2(PilotData& d, int count);
void PilotLanesAvx512(PilotData& d, int count);
void NormalLanesScalar(NormalData& d, int count);
void NormalLanesSse2(NormalData& d, int count);
void NormalLanesAvx2(NormalData& d, int count);
void NormalLanesAvx512(NormalData& d, int count);
void NearLanesScalar(const NearData& d);
void NearLanesSse2(const NearData& d);
void NearLanesAvx2(const NearData& d);
void NearLanesAvx512(const NearData& d);

}  // namespace wingman::lane
