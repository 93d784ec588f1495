#pragma once
/// Private to wingman_core: the per-step laws of the hot loop as inline functions. The public
/// functions of airframe.h and control.h are thin wrappers around these, and StepAircraft
/// (aircraft_step.cpp) compiles them into one body, so there is one definition of each
/// formula and the hot loop pays for no calls, no returned structs and no temporaries.
/// Changing an expression here changes the results (the reference test guards the bits).

#include <cmath>

#include "wingman/airframe.h"
#include "wingman/control.h"

namespace wingman::laws {

#define WINGMAN_HOT [[gnu::always_inline]] inline

/// Writes the flight condition of `s` to `*out`.
WINGMAN_HOT void ConditionOf(const AirframeParams& p, const AircraftState& s,
                             FlightCondition* out) {
  FlightCondition& f = *out;
  f.speed_mps = p.trim.speed_mps + s.lon[0];
  f.alpha_rad = p.trim.alpha_rad + s.lon[1];
  f.theta_rad = p.trim.theta_rad + s.lon[3];
  f.gamma_rad = f.theta_rad - f.alpha_rad;
  f.beta_rad = s.lat[0];
  f.phi_rad = s.lat[3];
  f.psi_rad = s.lat[4];
  f.course_rad = f.psi_rad + f.beta_rad;
  const double cg = std::cos(f.gamma_rad);
  f.cos_gamma = cg;
  f.vel_ned_mps = {f.speed_mps * cg * std::cos(f.course_rad),
                   f.speed_mps * cg * std::sin(f.course_rad), -f.speed_mps * std::sin(f.gamma_rad)};
  f.altitude_m = -s.pos_ned_m.z();
}

WINGMAN_HOT FlightCondition Condition(const AirframeParams& p, const AircraftState& s) {
  FlightCondition f;
  ConditionOf(p, s, &f);
  return f;
}

WINGMAN_HOT ActuatorCommand Saturate(const AirframeParams& p, const ActuatorCommand& u,
                                     bool* saturated) {
  const Trim& t = p.trim;
  const ActuatorLimits& l = p.limits;
  ActuatorCommand o;
  o.elevator_rad = Clamp(u.elevator_rad, l.elevator_min_rad - t.elevator_rad,
                         l.elevator_max_rad - t.elevator_rad);
  o.throttle =
      Clamp(u.throttle, l.throttle_min - p.throttle_trim, l.throttle_max - p.throttle_trim);
  o.aileron_rad =
      Clamp(u.aileron_rad, l.aileron_min_rad - t.aileron_rad, l.aileron_max_rad - t.aileron_rad);
  o.rudder_rad =
      Clamp(u.rudder_rad, l.rudder_min_rad - t.rudder_rad, l.rudder_max_rad - t.rudder_rad);
  if (saturated) {
    *saturated = o.elevator_rad != u.elevator_rad || o.throttle != u.throttle ||
                 o.aileron_rad != u.aileron_rad || o.rudder_rad != u.rudder_rad;
  }
  return o;
}

/// The linear part of the ZOH step: n.lon and n.lat from s and u (n.pos_ned_m untouched).
WINGMAN_HOT void ZohStep(const DiscreteAirframe& d, const AircraftState& s,
                         const ActuatorCommand& u, AircraftState* n) {
  n->lon = d.phi_lon * s.lon + d.gamma_lon * Eigen::Vector2d(u.elevator_rad, u.throttle);
  n->lat = d.phi_lat * s.lat + d.gamma_lat * Eigen::Vector2d(u.aileron_rad, u.rudder_rad);
}

/// StepAirframe with the state's flight condition at hand, in place: advances `*x` and
/// `*f` (the condition of `*x` on entry and on return).
WINGMAN_HOT void AdvanceAirframe(const AirframeParams& p, const DiscreteAirframe& d,
                                 const ActuatorCommand& u, AircraftState* x, FlightCondition* f) {
  const Vec3 v0 = f->vel_ned_mps;
  const Vec3 pos0 = x->pos_ned_m;
  const AircraftState s0 = *x;
  ZohStep(d, s0, u, x);
  ConditionOf(p, *x, f);
  x->pos_ned_m = pos0 + 0.5 * d.dt_s * (v0 + f->vel_ned_mps);
  f->altitude_m = -x->pos_ned_m.z();
}

WINGMAN_HOT void Derivatives(const AirframeParams& p, const AircraftState& s,
                             const ActuatorCommand& u, Vec4* lon_dot, Vec5* lat_dot) {
  *lon_dot = p.a_lon * s.lon + p.b_lon * Eigen::Vector2d(u.elevator_rad, u.throttle);
  *lat_dot = p.a_lat * s.lat + p.b_lat * Eigen::Vector2d(u.aileron_rad, u.rudder_rad);
}

/// One PID step in place: advances `*memory`, returns the output, sets `*saturated`.
WINGMAN_HOT double StepPid(const PidGains& g, PidMemory* memory, double error, double dt_s,
                           bool* saturated_out) {
  const PidMemory m = *memory;
  PidMemory& n = *memory;
  double derivative = 0.0;
  if (m.primed) {
    const double raw = (error - m.last_error) / dt_s;
    // Backward-Euler first-order filter on the derivative.
    n.filtered_derivative += dt_s / (g.derivative_filter_s + dt_s) * (raw - m.filtered_derivative);
    derivative = n.filtered_derivative;
  } else {
    n.filtered_derivative = 0.0;
  }
  n.last_error = error;
  n.primed = true;
  const double candidate = m.integral + error * dt_s;
  const double unsat = g.kp * error + g.ki * candidate + g.kd * derivative;
  const double out = Clamp(unsat, g.out_min, g.out_max);
  const bool saturated = out != unsat;
  // Conditional integration: keep the integral only when it does not push further into the limit.
  const bool winding = saturated && ((unsat > g.out_max && g.ki * error > 0.0) ||
                                     (unsat < g.out_min && g.ki * error < 0.0));
  n.integral = winding ? m.integral : candidate;
  *saturated_out = saturated;
  return winding ? Clamp(g.kp * error + g.ki * m.integral + g.kd * derivative, g.out_min, g.out_max)
                 : out;
}

WINGMAN_HOT PidStep UpdatePid(const PidGains& g, const PidMemory& m, double error, double dt_s) {
  PidStep r;
  r.memory = m;
  r.output = StepPid(g, &r.memory, error, dt_s, &r.saturated);
  return r;
}

/// The inner loops in place: advances `*memory`, writes the saturated command to `*command`,
/// returns whether an actuator was clipped.
WINGMAN_HOT bool StepInnerLoops(const AirframeParams& p, const InnerLoopGains& g,
                                InnerLoopMemory* memory, const AircraftState& s,
                                const AutopilotOutput& ap, double dt_s, ActuatorCommand* command) {
  const InnerLoopMemory m = *memory;
  const double e_theta = s.lon[3] - ap.theta_rad;
  const double e_speed = s.lon[0] - ap.speed_mps;
  const double e_beta = s.lat[0] - ap.beta_rad;
  const double e_phi = s.lat[3] - ap.phi_rad;
  const Eigen::Vector4d z_e(s.lon[1], s.lon[2], e_theta, m.int_theta);
  const Eigen::Vector2d z_t(e_speed, m.int_speed);
  Eigen::Matrix<double, 6, 1> z_l;
  z_l << e_beta, s.lat[1], s.lat[2], e_phi, m.int_beta, m.int_phi;

  ActuatorCommand raw;
  raw.elevator_rad = -g.k_elevator.dot(z_e);
  raw.throttle = -g.k_throttle.dot(z_t);
  const Eigen::Vector2d lat = -g.k_lateral * z_l;
  raw.aileron_rad = lat[0];
  raw.rudder_rad = lat[1];
  bool saturated = false;
  const ActuatorCommand u = laws::Saturate(p, raw, &saturated);
  *command = u;

  // Anti-windup: an integrator is frozen when its next increment would push a saturated
  // actuator further past its limit.
  auto pushes = [](double du, double excess) { return excess != 0.0 && du * excess > 0.0; };
  InnerLoopMemory& n = *memory;
  const double ex_e = raw.elevator_rad - u.elevator_rad, ex_t = raw.throttle - u.throttle;
  const double ex_a = raw.aileron_rad - u.aileron_rad, ex_r = raw.rudder_rad - u.rudder_rad;
  if (!pushes(-g.k_elevator[3] * e_theta, ex_e)) n.int_theta += e_theta * dt_s;
  if (!pushes(-g.k_throttle[1] * e_speed, ex_t)) n.int_speed += e_speed * dt_s;
  if (!pushes(-g.k_lateral(0, 4) * e_beta, ex_a) && !pushes(-g.k_lateral(1, 4) * e_beta, ex_r)) {
    n.int_beta += e_beta * dt_s;
  }
  if (!pushes(-g.k_lateral(0, 5) * e_phi, ex_a) && !pushes(-g.k_lateral(1, 5) * e_phi, ex_r)) {
    n.int_phi += e_phi * dt_s;
  }
  return saturated;
}

WINGMAN_HOT InnerLoopStep UpdateInnerLoops(const AirframeParams& p, const InnerLoopGains& g,
                                           const InnerLoopMemory& m, const AircraftState& s,
                                           const AutopilotOutput& ap, double dt_s) {
  InnerLoopStep r;
  r.memory = m;
  r.saturated = StepInnerLoops(p, g, &r.memory, s, ap, dt_s, &r.command);
  return r;
}

/// The autopilots in place: advances `*memory`, writes the output to `*out`.
WINGMAN_HOT void StepAutopilot(const AirframeParams& p, const AutopilotGains& g,
                               AutopilotMemory* memory, const AircraftState& s,
                               const FlightCondition& f, const AutopilotTargets& t, double dt_s,
                               double bank_offset_rad, AutopilotOutput* out) {
  bool saturated;  // the autopilots do not report it
  const double hdot = -f.vel_ned_mps.z();
  double hdot_cmd;
  if (t.hold_altitude) {  // PD altitude -> desired vertical speed (Fig. 2a)
    hdot_cmd =
        StepPid(g.altitude, &memory->altitude, t.altitude_m - f.altitude_m, dt_s, &saturated);
  } else {
    hdot_cmd = Clamp(t.vertical_speed_mps, g.altitude.out_min, g.altitude.out_max);
    memory->altitude = PidMemory{};  // a later altitude capture starts without history
  }
  out->theta_rad =
      StepPid(g.vertical_speed, &memory->vertical_speed, hdot_cmd - hdot, dt_s, &saturated);
  const double hd =
      StepPid(g.heading, &memory->heading, t.heading_rad - s.lat[4], dt_s, &saturated);
  out->phi_rad = Clamp(hd + bank_offset_rad, g.heading.out_min, g.heading.out_max);
  out->beta_rad = t.sideslip_rad;
  out->speed_mps = Clamp(t.speed_mps - p.trim.speed_mps, -g.speed_limit_mps, g.speed_limit_mps);
}

WINGMAN_HOT AutopilotStep UpdateAutopilot(const AirframeParams& p, const AutopilotGains& g,
                                          const AutopilotMemory& m, const AircraftState& s,
                                          const FlightCondition& f, const AutopilotTargets& t,
                                          double dt_s, double bank_offset_rad) {
  AutopilotStep r;
  r.memory = m;
  StepAutopilot(p, g, &r.memory, s, f, t, dt_s, bank_offset_rad, &r.output);
  return r;
}

#undef WINGMAN_HOT

}  // namespace wingman::laws
