#pragma once
/// Private to wingman_core: the public structs (Eigen, AoS) to and from the lane structs of
/// step_laws.h with V = double, for the wrappers of airframe.h and control.h and for the
/// aircraft stage's binding and scatter (aircraft_step.cpp).

#include "lanes/step_laws.h"
#include "wingman/airframe.h"
#include "wingman/control.h"

namespace wingman::laws {

/// The step's plant from the airframe (trim, limits, A and B) and, when given, the ZOH
/// matrices and the LQR gains.
inline Plant MakePlant(const AirframeParams& p, const DiscreteAirframe* d = nullptr,
                       const InnerLoopGains* g = nullptr) {
  Plant k{};
  const Trim& t = p.trim;
  const ActuatorLimits& l = p.limits;
  k.dt_s = d ? d->dt_s : 0.0;
  k.trim_speed_mps = t.speed_mps;
  k.trim_alpha_rad = t.alpha_rad;
  k.trim_theta_rad = t.theta_rad;
  const double lo[4] = {l.elevator_min_rad - t.elevator_rad, l.throttle_min - p.throttle_trim,
                        l.aileron_min_rad - t.aileron_rad, l.rudder_min_rad - t.rudder_rad};
  const double hi[4] = {l.elevator_max_rad - t.elevator_rad, l.throttle_max - p.throttle_trim,
                        l.aileron_max_rad - t.aileron_rad, l.rudder_max_rad - t.rudder_rad};
  for (int i = 0; i < 4; ++i) {
    k.command_min[i] = lo[i];
    k.command_max[i] = hi[i];
  }
  auto rows = [](const auto& m, double* out) {
    for (int i = 0; i < m.rows(); ++i) {
      for (int j = 0; j < m.cols(); ++j) out[i * m.cols() + j] = m(i, j);
    }
  };
  rows(p.a_lon, k.a_lon);
  rows(p.b_lon, k.b_lon);
  rows(p.a_lat, k.a_lat);
  rows(p.b_lat, k.b_lat);
  if (d) {
    rows(d->phi_lon, k.phi_lon);
    rows(d->gamma_lon, k.gamma_lon);
    rows(d->phi_lat, k.phi_lat);
    rows(d->gamma_lat, k.gamma_lat);
  }
  if (g) {
    rows(g->k_elevator, k.k_elevator);
    rows(g->k_throttle, k.k_throttle);
    rows(g->k_lateral, k.k_lateral);
  }
  return k;
}

inline State<double> ToLane(const AircraftState& x) {
  State<double> s;
  for (int i = 0; i < 4; ++i) s.lon[i] = x.lon[i];
  for (int i = 0; i < 5; ++i) s.lat[i] = x.lat[i];
  for (int i = 0; i < 3; ++i) s.pos[i] = x.pos_ned_m[i];
  return s;
}
inline AircraftState FromLane(const State<double>& s) {
  AircraftState x;
  for (int i = 0; i < 4; ++i) x.lon[i] = s.lon[i];
  for (int i = 0; i < 5; ++i) x.lat[i] = s.lat[i];
  for (int i = 0; i < 3; ++i) x.pos_ned_m[i] = s.pos[i];
  return x;
}

inline Condition<double> ToLane(const FlightCondition& f) {
  return {f.speed_mps, f.alpha_rad,
          f.theta_rad, f.gamma_rad,
          f.phi_rad,   f.psi_rad,
          f.beta_rad,  f.course_rad,
          f.cos_gamma, {f.vel_ned_mps[0], f.vel_ned_mps[1], f.vel_ned_mps[2]},
          f.altitude_m};
}
inline FlightCondition FromLane(const Condition<double>& c) {
  FlightCondition f;
  f.speed_mps = c.speed;
  f.alpha_rad = c.alpha;
  f.theta_rad = c.theta;
  f.gamma_rad = c.gamma;
  f.phi_rad = c.phi;
  f.psi_rad = c.psi;
  f.beta_rad = c.beta;
  f.course_rad = c.course;
  f.cos_gamma = c.cos_gamma;
  f.vel_ned_mps = {c.vel[0], c.vel[1], c.vel[2]};
  f.altitude_m = c.altitude;
  return f;
}

inline Pid<double> ToLane(const PidGains& g, double dt_s) {
  return {g.kp, g.ki, g.kd, FilterGain(g.derivative_filter_s, dt_s), g.out_min, g.out_max};
}
inline PidMem<double> ToLane(const PidMemory& m) {
  return {m.integral, m.filtered_derivative, m.last_error, m.primed};
}
inline PidMemory FromLane(const PidMem<double>& m) {
  return {m.integral, m.filtered_derivative, m.last_error, m.primed};
}

inline Command<double> ToLane(const ActuatorCommand& u) {
  return {{u.elevator_rad, u.throttle, u.aileron_rad, u.rudder_rad}};
}
inline ActuatorCommand FromLane(const Command<double>& c) {
  return {c.u[0], c.u[1], c.u[2], c.u[3]};
}

inline Targets<double> ToLane(const AutopilotTargets& t) {
  return {t.hold_altitude, t.altitude_m,   t.vertical_speed_mps,
          t.heading_rad,   t.sideslip_rad, t.speed_mps};
}
inline ApOutput<double> ToLane(const AutopilotOutput& o) {
  return {o.theta_rad, o.phi_rad, o.beta_rad, o.speed_mps};
}
inline AutopilotOutput FromLane(const ApOutput<double>& o) {
  return {o.theta, o.phi, o.beta, o.speed};
}

/// UpdatePid (control.h) inline, for the laws that run it every step (formation.cpp).
[[gnu::always_inline]] inline PidStep UpdatePid(const PidGains& g, const PidMemory& m, double error,
                                                double dt_s) {
  PidMem<double> mem = ToLane(m);
  PidStep r;
  r.output = StepPid(ToLane(g, dt_s), &mem, error, dt_s, &r.saturated);
  r.memory = FromLane(mem);
  return r;
}

}  // namespace wingman::laws
