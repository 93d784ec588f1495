#pragma once
/// Private to wingman_core: the per-step laws of the hot loop, written once over a lane type V
/// (lane.h: `double`, the one-lane case, or an xsimd batch). The public functions of
/// airframe.h and control.h call them with V = double; the aircraft stage (step_kernel.h)
/// calls them with the lane type of the path it runs, so every path executes the same IEEE
/// operations in the same order. This header includes no Eigen: the SIMD translation units
/// that include it are built for other targets and must not emit inline code shared with the
/// rest of the program. Changing an expression here changes the results (the reference test
/// guards the bits).

#include <limits>

#include "lanes/lane.h"

namespace wingman::laws {

#define WINGMAN_HOT [[gnu::always_inline]] inline

using lane::Abs;
using lane::Clamp;
using lane::Mask;
using lane::Neg;
using lane::Not;
using lane::Select;

inline constexpr double kGravity = 9.80665;  // kG0 of types.h, which this header cannot see

/// The plant of one scenario, as the step reads it: plain row-major arrays.
struct Plant {
  double dt_s;
  double trim_speed_mps, trim_alpha_rad, trim_theta_rad;
  double command_min[4], command_max[4];  ///< elevator, throttle, aileron, rudder deviations
  double phi_lon[16], gamma_lon[8], phi_lat[25], gamma_lat[10];  ///< ZOH (Discretise)
  double a_lon[16], b_lon[8], a_lat[25], b_lat[10];              ///< continuous, for the metrics
  double k_elevator[4], k_throttle[2], k_lateral[12];            ///< LQR gains
  double envelope_speed_mps, envelope_alpha_rad, envelope_bank_rad, envelope_pitch_rad;
};

/// A PID's gains, with its derivative filter's as its gain over one step, dt / (filter + dt)
/// (FilterGain): a division worked out once per gain set rather than at every step.
template <class V>
struct Pid {
  V kp, ki, kd, filter_gain, out_min, out_max;
};
/// The derivative filter's gain over a step of `dt_s`, exactly as StepPid once divided it.
inline double FilterGain(double filter_s, double dt_s) { return dt_s / (filter_s + dt_s); }
template <class V>
struct PidMem {
  V integral, filtered_derivative, last_error;
  Mask<V> primed;
};
template <class V>
struct Condition {
  V speed, alpha, theta, gamma, phi, psi, beta, course, cos_gamma, vel[3], altitude;
};
template <class V>
struct State {
  V lon[4], lat[5], pos[3];
};
template <class V>
struct Command {
  V u[4];  ///< elevator, throttle, aileron, rudder (deviations from trim)
};
template <class V>
struct Targets {
  Mask<V> hold_altitude;
  V altitude, vertical_speed, heading, sideslip, speed;
};
template <class V>
struct ApOutput {
  V theta, phi, beta, speed;
};

/// The condition's angles and speed from the state (ConditionOf before its trigonometry).
template <class V>
WINGMAN_HOT void ConditionAngles(const Plant& p, const State<V>& s, Condition<V>* out) {
  Condition<V>& f = *out;
  f.speed = V(p.trim_speed_mps) + s.lon[0];
  f.alpha = V(p.trim_alpha_rad) + s.lon[1];
  f.theta = V(p.trim_theta_rad) + s.lon[3];
  f.gamma = f.theta - f.alpha;
  f.beta = s.lat[0];
  f.phi = s.lat[3];
  f.psi = s.lat[4];
  f.course = f.psi + f.beta;
}

/// The condition's NED velocity from the speed and the sines and cosines of gamma (`sg`, `cg`)
/// and of the course (`sc`, `cc`).
template <class V>
WINGMAN_HOT void ConditionVelocity(const V& sg, const V& cg, const V& sc, const V& cc,
                                   Condition<V>* out) {
  Condition<V>& f = *out;
  f.cos_gamma = cg;
  f.vel[0] = f.speed * cg * cc;
  f.vel[1] = f.speed * cg * sc;
  f.vel[2] = Neg(f.speed) * sg;
}

/// `*f` from the state: speed, angles, the NED velocity (two sincos), the altitude.
template <class V>
WINGMAN_HOT void ConditionOf(const Plant& p, const State<V>& s, Condition<V>* out) {
  ConditionAngles(p, s, out);
  V sg, cg, sc, cc;
  lane::SinCos(out->gamma, &sg, &cg);
  lane::SinCos(out->course, &sc, &cc);
  ConditionVelocity(sg, cg, sc, cc, out);
  out->altitude = Neg(s.pos[2]);
}

/// Clamps the command to the actuator limits; returns whether any was clipped.
template <class V>
WINGMAN_HOT Mask<V> Saturate(const Plant& p, const Command<V>& u, Command<V>* o) {
  Mask<V> clipped(false);
  for (int k = 0; k < 4; ++k) {
    o->u[k] = Clamp(u.u[k], V(p.command_min[k]), V(p.command_max[k]));
    clipped = clipped || Not(o->u[k] == u.u[k]);
  }
  return clipped;
}

/// y = A x + B u for row-major A (rows x cols) and B (rows x 2), left to right.
template <class V, int Rows>
WINGMAN_HOT void Affine(const double* a, const double* b, const V* x, const V& u0, const V& u1,
                        V* y) {
  for (int i = 0; i < Rows; ++i) {
    V ax = V(a[i * Rows]) * x[0];
    for (int j = 1; j < Rows; ++j) ax = ax + V(a[i * Rows + j]) * x[j];
    y[i] = ax + (V(b[2 * i]) * u0 + V(b[2 * i + 1]) * u1);
  }
}

/// The linear part of the ZOH step (Discretise): n.lon and n.lat from s and u.
template <class V>
WINGMAN_HOT void ZohStep(const Plant& p, const State<V>& s, const Command<V>& u, State<V>* n) {
  Affine<V, 4>(p.phi_lon, p.gamma_lon, s.lon, u.u[0], u.u[1], n->lon);
  Affine<V, 5>(p.phi_lat, p.gamma_lat, s.lat, u.u[2], u.u[3], n->lat);
}

/// Navigation over the step by the trapezoid of the two velocities: `pos` from `pos0`.
template <class V>
WINGMAN_HOT void Navigate(const Plant& p, const V* pos0, const V* v0, const V* v1, V* pos) {
  const V h = V(0.5 * p.dt_s);
  for (int k = 0; k < 3; ++k) pos[k] = pos0[k] + h * (v0[k] + v1[k]);
}

/// One airframe step in place: the ZOH step, the condition of the new state, navigation by
/// the trapezoid of the two velocities. `*f` is the condition of `*x` on entry and on return.
template <class V>
WINGMAN_HOT void AdvanceAirframe(const Plant& p, const Command<V>& u, State<V>* x,
                                 Condition<V>* f) {
  const State<V> s0 = *x;
  const V v0[3] = {f->vel[0], f->vel[1], f->vel[2]};
  ZohStep(p, s0, u, x);
  ConditionOf(p, *x, f);
  Navigate(p, s0.pos, v0, f->vel, x->pos);
  f->altitude = Neg(x->pos[2]);
}

/// The state derivatives under the command: lon_dot = A_lon x + B_lon u, lat_dot likewise.
template <class V>
WINGMAN_HOT void Derivatives(const Plant& p, const State<V>& s, const Command<V>& u, V* lon_dot,
                             V* lat_dot) {
  Affine<V, 4>(p.a_lon, p.b_lon, s.lon, u.u[0], u.u[1], lon_dot);
  Affine<V, 5>(p.a_lat, p.b_lat, s.lat, u.u[2], u.u[3], lat_dot);
}

/// One PID step in place: advances `*memory`, returns the output, sets `*saturated`.
template <class V>
WINGMAN_HOT V StepPid(const Pid<V>& g, PidMem<V>* memory, const V& error, const V& dt,
                      Mask<V>* saturated_out) {
  const PidMem<V> m = *memory;
  PidMem<V>& n = *memory;
  // Backward-Euler first-order filter on the derivative, from the second step on.
  const V raw = (error - m.last_error) / dt;
  const V filtered = m.filtered_derivative + g.filter_gain * (raw - m.filtered_derivative);
  n.filtered_derivative = Select(m.primed, filtered, V(0.0));
  const V derivative = n.filtered_derivative;
  n.last_error = error;
  n.primed = Mask<V>(true);
  const V candidate = m.integral + error * dt;
  const V unsat = g.kp * error + g.ki * candidate + g.kd * derivative;
  const V out = Clamp(unsat, g.out_min, g.out_max);
  const Mask<V> saturated = Not(out == unsat);
  // Conditional integration: keep the integral only when it does not push further into the limit.
  const V ki_e = g.ki * error;
  const Mask<V> winding =
      saturated && ((unsat > g.out_max && ki_e > V(0.0)) || (unsat < g.out_min && ki_e < V(0.0)));
  n.integral = Select(winding, m.integral, candidate);
  *saturated_out = saturated;
  const V held = Clamp(g.kp * error + g.ki * m.integral + g.kd * derivative, g.out_min, g.out_max);
  return Select(winding, held, out);
}

/// The inner loops in place (Sect. III): advances the integrators `integ` (theta, speed, beta,
/// phi), writes the saturated command, returns whether an actuator was clipped.
template <class V>
WINGMAN_HOT Mask<V> StepInnerLoops(const Plant& p, V* integ, const State<V>& s,
                                   const ApOutput<V>& ap, const V& dt, Command<V>* command) {
  const V e_theta = s.lon[3] - ap.theta;
  const V e_speed = s.lon[0] - ap.speed;
  const V e_beta = s.lat[0] - ap.beta;
  const V e_phi = s.lat[3] - ap.phi;
  const V z_e[4] = {s.lon[1], s.lon[2], e_theta, integ[0]};
  const V z_t[2] = {e_speed, integ[1]};
  const V z_l[6] = {e_beta, s.lat[1], s.lat[2], e_phi, integ[2], integ[3]};
  auto dot = [](const double* k, const V* z, int len) {
    V acc = V(k[0]) * z[0];
    for (int j = 1; j < len; ++j) acc = acc + V(k[j]) * z[j];
    return acc;
  };
  Command<V> raw;
  raw.u[0] = Neg(dot(p.k_elevator, z_e, 4));
  raw.u[1] = Neg(dot(p.k_throttle, z_t, 2));
  raw.u[2] = Neg(dot(p.k_lateral, z_l, 6));
  raw.u[3] = Neg(dot(p.k_lateral + 6, z_l, 6));
  const Mask<V> saturated = Saturate(p, raw, command);

  // Anti-windup: an integrator is frozen when its next increment would push a saturated
  // actuator further past its limit.
  auto pushes = [](const V& du, const V& excess) {
    return Not(excess == V(0.0)) && du * excess > V(0.0);
  };
  V ex[4];
  for (int k = 0; k < 4; ++k) ex[k] = raw.u[k] - command->u[k];
  const Mask<V> hold_theta = pushes(V(-p.k_elevator[3]) * e_theta, ex[0]);
  const Mask<V> hold_speed = pushes(V(-p.k_throttle[1]) * e_speed, ex[1]);
  const Mask<V> hold_beta =
      pushes(V(-p.k_lateral[4]) * e_beta, ex[2]) || pushes(V(-p.k_lateral[6 + 4]) * e_beta, ex[3]);
  const Mask<V> hold_phi =
      pushes(V(-p.k_lateral[5]) * e_phi, ex[2]) || pushes(V(-p.k_lateral[6 + 5]) * e_phi, ex[3]);
  integ[0] = Select(hold_theta, integ[0], integ[0] + e_theta * dt);
  integ[1] = Select(hold_speed, integ[1], integ[1] + e_speed * dt);
  integ[2] = Select(hold_beta, integ[2], integ[2] + e_beta * dt);
  integ[3] = Select(hold_phi, integ[3], integ[3] + e_phi * dt);
  return saturated;
}

/// The autopilots in place (Fig. 2): altitude or vertical speed, heading with the bank offset,
/// sideslip and speed; advances the three PIDs' memory (altitude, vertical speed, heading).
template <class V>
WINGMAN_HOT void StepAutopilot(const Plant& p, const Pid<V>* gains, const V& speed_limit,
                               PidMem<V>* memory, const State<V>& s, const Condition<V>& f,
                               const Targets<V>& t, const V& dt, const V& bank_offset,
                               ApOutput<V>* out) {
  Mask<V> saturated;  // the autopilots do not report it
  const V hdot = Neg(f.vel[2]);
  // PD altitude -> desired vertical speed (Fig. 2a), or the commanded vertical speed; a later
  // altitude capture starts without history.
  PidMem<V> alt = memory[0];
  const V hold_cmd = StepPid(gains[0], &alt, t.altitude - f.altitude, dt, &saturated);
  const V free_cmd = Clamp(t.vertical_speed, gains[0].out_min, gains[0].out_max);
  memory[0].integral = Select(t.hold_altitude, alt.integral, V(0.0));
  memory[0].filtered_derivative = Select(t.hold_altitude, alt.filtered_derivative, V(0.0));
  memory[0].last_error = Select(t.hold_altitude, alt.last_error, V(0.0));
  memory[0].primed = t.hold_altitude;
  const V hdot_cmd = Select(t.hold_altitude, hold_cmd, free_cmd);
  out->theta = StepPid(gains[1], &memory[1], hdot_cmd - hdot, dt, &saturated);
  const V hd = StepPid(gains[2], &memory[2], t.heading - s.lat[4], dt, &saturated);
  out->phi = Clamp(hd + bank_offset, gains[2].out_min, gains[2].out_max);
  out->beta = t.sideslip;
  out->speed = Clamp(t.speed - V(p.trim_speed_mps), Neg(speed_limit), speed_limit);
}

/// One follower's inputs to the APF formation control at t (UpdateApfControl, formation.h).
template <class V>
struct ApfControlInput {
  V follower_vel[2];  ///< ground velocity, north and east
  V follower_psi, follower_down;
  V leader_vel[2];
  V leader_heading, leader_speed, leader_vertical_speed, leader_down;
  V slot_height;
  V cmd_forward, cmd_lateral, cmd_up;  ///< the APF's velocity commands (eq 23)
};
template <class V>
struct ApfControlOutput {
  V heading, speed, vertical_speed, bank_offset;
};

/// The APF formation-control block (UpdateApfControl): eq 24, the velocity difference in the
/// follower's heading frame; eqs 25-26, the velocity and (2D) height errors through their
/// PIDs (`gains`, `memory`: lateral, forward, height).
/// `cos_psi` and `sin_psi`: FollowerFrame's, Cos and Sin of in.follower_psi (the caller takes
/// them first, before its other inputs are live).
template <class V>
WINGMAN_HOT void ApfControl(const Pid<V>* gains, bool planar, const V& dt,
                            const ApfControlInput<V>& in, const V& cos_psi, const V& sin_psi,
                            PidMem<V>* memory, ApfControlOutput<V>* out) {
  // eq 24: [dV_N, dV_E] in the follower frame = R(psi_F) (V_F - V_L).
  const V dn = in.follower_vel[0] - in.leader_vel[0];
  const V de = in.follower_vel[1] - in.leader_vel[1];
  const V &c = cos_psi, &s = sin_psi;
  const V dv_x = c * dn + s * de;
  const V dv_y = Neg(s) * dn + c * de;
  // eq 26: velocity errors against the APF commands.
  const V f_dot_error = in.cmd_forward - dv_x;
  const V l_dot_error = in.cmd_lateral - dv_y;
  Mask<V> saturated;  // not reported
  const V lateral = StepPid(gains[0], &memory[0], l_dot_error, dt, &saturated);
  const V forward = StepPid(gains[1], &memory[1], f_dot_error, dt, &saturated);
  out->bank_offset = lateral;
  out->heading = in.follower_psi + lane::WrapPi(in.leader_heading - in.follower_psi);
  out->speed = in.leader_speed + in.cmd_forward + forward;
  V vs;
  if (planar) {
    // eqs 25-26: dh = h_F - h_L, h_error = h_APF - dh.
    const V h_error = in.slot_height - (in.leader_down - in.follower_down);
    vs = in.leader_vertical_speed + StepPid(gains[2], &memory[2], h_error, dt, &saturated);
  } else {
    vs = in.leader_vertical_speed + in.cmd_up;  // h_Vclear
  }
  out->vertical_speed = Clamp(vs, gains[2].out_min, gains[2].out_max);
}

// ---- the world metrics' checks (Flight::WorldMetrics; NearStage runs eight runs' at once) ----
// A check changes its metrics only when its distance is not beyond its threshold, `*unchanged_sq`:
// UnchangedBeyondSq of its reach (the squared reach with a relative 1e-9 above the rounding, +inf
// with an open event), which its last change left. Each check updates its least and when, and
// returns the lanes whose events the run must look at (Flight's attend part: Track, then the
// threshold again with the event's state): those with a threshold of +inf (an open event, or the
// first check) and those under the event's limit.

/// The threshold of a check whose metrics change only below `reach` and that has no open event:
/// the squared reach with a relative 1e-9 above the rounding (NaN for a NaN reach, which no
/// squared distance is above).
template <class V>
WINGMAN_HOT V UnchangedBeyondSq(const V& reach) {
  return reach * reach * V(1 + 1e-9);
}

/// A pair's separation at t from its squared distance `d2`; `sep` the separation event's limit.
template <class V>
WINGMAN_HOT Mask<V> PairCheck(const V& d2, const V& sep, const V& t, V* least, V* when,
                              V* unchanged_sq) {
  const Mask<V> near = Not(d2 > *unchanged_sq);
  if (!lane::Any(near)) return near;  // nothing changes
  const V d = lane::Sqrt(d2);         // Eigen's norm()
  const Mask<V> lower = near && d < *least;
  *least = Select(lower, d, *least);
  *when = Select(lower, t, *when);
  const Mask<V> look =
      near && (d < sep || *unchanged_sq == V(std::numeric_limits<double>::infinity()));
  const V reach = Select(*least < sep, sep, *least);  // std::max(least, sep)
  *unchanged_sq = Select(near, UnchangedBeyondSq(reach), *unchanged_sq);
  return look;
}

/// A no-fly zone (an infinite cylinder between a floor and a ceiling).
template <class V>
struct ZoneShape {
  V north, east, radius, floor, ceiling;
};

/// Clearance (world.h) of zone `z` from `pos`, in the lanes of `where` (the others' may lack the
/// slant distance's hypot).
template <class V>
WINGMAN_HOT V ZoneClearance(const V* pos, const ZoneShape<V>& z, const Mask<V>& where) {
  const V dx = pos[0] - z.north, dy = pos[1] - z.east;
  const V radial = lane::Sqrt(dx * dx + dy * dy) - z.radius;  // Eigen's norm() of the two
  const V alt = Neg(pos[2]);
  const V vertical =
      Select(alt > z.ceiling, alt - z.ceiling, Select(alt < z.floor, z.floor - alt, V(0.0)));
  const V c = Select(vertical <= V(0.0), radial, vertical);
  const Mask<V> slant = where && Not(vertical <= V(0.0)) && Not(radial <= V(0.0));
  return lane::Any(slant) ? Select(slant, lane::Hypot(radial, vertical), c) : c;
}

/// Aircraft at `pos`'s clearance of zone `z` at t (Clearance, world.h), `*clearance`, and the
/// time inside over [t, t + dt) when `interval`; `*near` whether the check was not beyond its
/// threshold (the others' clearance is not used). Looked at: inside, or +inf.
template <class V>
WINGMAN_HOT Mask<V> ZoneCheck(const V* pos, const ZoneShape<V>& z, const V& t, const V& dt,
                              const Mask<V>& interval, V* least, V* when, V* inside,
                              V* unchanged_sq, V* clearance, Mask<V>* near_out) {
  const V dx = pos[0] - z.north, dy = pos[1] - z.east, dz = pos[2] - pos[2];
  const Mask<V> near =
      Not(dx * dx + dy * dy + dz * dz > *unchanged_sq);  // the centre at the height
  *near_out = near;
  if (!lane::Any(near)) return near;  // nothing changes (`*clearance` is not used)
  const V c = ZoneClearance(pos, z, near);
  const Mask<V> lower = near && c < *least;
  *least = Select(lower, c, *least);
  *when = Select(lower, t, *when);
  *inside = Select(near && c < V(0.0) && interval, *inside + dt, *inside);
  const Mask<V> look =
      near && (c < V(0.0) || *unchanged_sq == V(std::numeric_limits<double>::infinity()));
  const V reach = Select(*least < V(0.0), V(0.0), *least) + z.radius;  // max(least, 0) + r
  *unchanged_sq = Select(near, UnchangedBeyondSq(reach), *unchanged_sq);
  *clearance = c;
  return look;
}

/// A run-wide least (a zone's over the followers, in their order): `value` of `who` at t
/// where `on` and below it.
template <class V>
WINGMAN_HOT void LeastOf(const Mask<V>& on, const V& value, const V& who, const V& t, V* least,
                         V* least_who, V* when) {
  const Mask<V> lower = on && value < *least;
  *least = Select(lower, value, *least);
  *least_who = Select(lower, who, *least_who);
  *when = Select(lower, t, *when);
}

/// The leader's pilot at t (LeaderHeadingTarget, leader.h), after its scalar part (the route's
/// leg, RouteLeg): the course to fly, the wind correction and the heading to order.
template <class V>
struct PilotInput {
  Mask<V> route;       ///< route mode: the course is the leg's, less the intercept
  Mask<V> track;       ///< track mode: the heading is returned unwrapped as it is
  V leg_course;        ///< route: the leg's course
  V cross_track;       ///< route: right of the leg, m
  V capture_distance;  ///< route: LeaderGuidance::capture_distance_m
  V max_intercept;     ///< route: LeaderGuidance::max_intercept_rad
  V track_course;      ///< track: the ground track ordered last
  V wind[2];           ///< north, east
  V airspeed, psi;     ///< the leader's airspeed and (unwrapped) heading
};

/// The ground course the pilot flies: a route's leg course less the intercept angle onto it
/// (RouteCourse), or the ordered track.
template <class V>
WINGMAN_HOT V PilotCourse(const PilotInput<V>& in) {
  const V intercept = Clamp(lane::Atan(in.cross_track / in.capture_distance), Neg(in.max_intercept),
                            in.max_intercept);
  return Select(in.route, in.leg_course - intercept, in.track_course);
}

/// The heading that makes good the ground course `course` in the wind (WindCorrectedHeading):
/// the course itself when no heading does.
template <class V>
WINGMAN_HOT V WindCorrected(const V& course, const V* wind, const V& airspeed) {
  // right = (-sin, cos); across = wind . right, summed as Eigen's two-term dot.
  V sn, cs;
  lane::SinCos(course, &sn, &cs);
  const V across = wind[0] * Neg(sn) + wind[1] * cs;
  return Select(airspeed <= Abs(across), course, course - lane::Asin(across / airspeed));
}

/// The heading the pilot orders (LeaderHeadingTarget): the wind-corrected course, unwrapped
/// as ordered in track mode, else the nearest turn from the present heading.
template <class V>
WINGMAN_HOT V PilotHeading(const PilotInput<V>& in) {
  const V psi = WindCorrected(PilotCourse(in), in.wind, in.airspeed);
  return Select(in.track, psi, in.psi + lane::WrapPi(psi - in.psi));
}

#undef WINGMAN_HOT

}  // namespace wingman::laws
