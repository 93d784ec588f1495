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

inline FlightCondition Condition(const AirframeParams& p, const AircraftState& s) {
  FlightCondition f;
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
  return f;
}

inline ActuatorCommand Saturate(const AirframeParams& p, const ActuatorCommand& u,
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
inline void ZohStep(const DiscreteAirframe& d, const AircraftState& s, const ActuatorCommand& u,
                    AircraftState* n) {
  n->lon = d.phi_lon * s.lon + d.gamma_lon * Eigen::Vector2d(u.elevator_rad, u.throttle);
  n->lat = d.phi_lat * s.lat + d.gamma_lat * Eigen::Vector2d(u.aileron_rad, u.rudder_rad);
}

/// StepAirframe with the state's flight condition at hand; `fs` and `fn` may be one object.
inline AircraftState StepAirframe(const AirframeParams& p, const DiscreteAirframe& d,
                                  const AircraftState& s, const FlightCondition& fs,
                                  const ActuatorCommand& u, FlightCondition* fn) {
  const Vec3 v0 = fs.vel_ned_mps;
  AircraftState n;
  ZohStep(d, s, u, &n);
  n.pos_ned_m = s.pos_ned_m;
  *fn = laws::Condition(p, n);
  n.pos_ned_m = s.pos_ned_m + 0.5 * d.dt_s * (v0 + fn->vel_ned_mps);
  fn->altitude_m = -n.pos_ned_m.z();
  return n;
}

inline void Derivatives(const AirframeParams& p, const AircraftState& s, const ActuatorCommand& u,
                        Vec4* lon_dot, Vec5* lat_dot) {
  *lon_dot = p.a_lon * s.lon + p.b_lon * Eigen::Vector2d(u.elevator_rad, u.throttle);
  *lat_dot = p.a_lat * s.lat + p.b_lat * Eigen::Vector2d(u.aileron_rad, u.rudder_rad);
}

inline PidStep UpdatePid(const PidGains& g, const PidMemory& m, double error, double dt_s) {
  PidMemory n = m;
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
  const double final_out =
      winding ? Clamp(g.kp * error + g.ki * m.integral + g.kd * derivative, g.out_min, g.out_max)
              : out;
  return {final_out, n, saturated};
}

inline InnerLoopStep UpdateInnerLoops(const AirframeParams& p, const InnerLoopGains& g,
                                      const InnerLoopMemory& m, const AircraftState& s,
                                      const AutopilotOutput& ap, double dt_s) {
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

  // Anti-windup: an integrator is frozen when its next increment would push a saturated
  // actuator further past its limit.
  auto pushes = [](double du, double excess) { return excess != 0.0 && du * excess > 0.0; };
  InnerLoopMemory n = m;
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
  return {u, n, saturated};
}

inline AutopilotStep UpdateAutopilot(const AirframeParams& p, const AutopilotGains& g,
                                     const AutopilotMemory& m, const AircraftState& s,
                                     const FlightCondition& f, const AutopilotTargets& t,
                                     double dt_s, double bank_offset_rad) {
  AutopilotStep out;
  out.memory = m;
  const double hdot = -f.vel_ned_mps.z();
  double hdot_cmd;
  if (t.hold_altitude) {  // PD altitude -> desired vertical speed (Fig. 2a)
    const PidStep alt = laws::UpdatePid(g.altitude, m.altitude, t.altitude_m - f.altitude_m, dt_s);
    hdot_cmd = alt.output;
    out.memory.altitude = alt.memory;
  } else {
    hdot_cmd = Clamp(t.vertical_speed_mps, g.altitude.out_min, g.altitude.out_max);
    out.memory.altitude = PidMemory{};  // a later altitude capture starts without history
  }
  const PidStep vs = laws::UpdatePid(g.vertical_speed, m.vertical_speed, hdot_cmd - hdot, dt_s);
  out.memory.vertical_speed = vs.memory;
  const PidStep hd = laws::UpdatePid(g.heading, m.heading, t.heading_rad - s.lat[4], dt_s);
  out.memory.heading = hd.memory;
  out.output.theta_rad = vs.output;
  out.output.phi_rad = Clamp(hd.output + bank_offset_rad, g.heading.out_min, g.heading.out_max);
  out.output.beta_rad = t.sideslip_rad;
  out.output.speed_mps =
      Clamp(t.speed_mps - p.trim.speed_mps, -g.speed_limit_mps, g.speed_limit_mps);
  return out;
}

}  // namespace wingman::laws
