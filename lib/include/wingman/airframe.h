#pragma once
/// The linearised fixed-wing airframe of paper Sect. IV: small-perturbation longitudinal
/// [V, alpha, q, theta] and lateral-directional [beta, p, r, phi, psi] models (eqs 4-6) about
/// the trim of Table 1, actuator limits, exact ZOH stepping and nonlinear navigation to NED.

#include <Eigen/Core>
#include <string>

#include "wingman/types.h"

namespace wingman {

/// Trim condition (paper Table 1). Angles in radians, absolute values.
struct Trim {
  double speed_mps{82.3111};
  double altitude_m{10000.0 * kFtToM};
  double alpha_rad{Deg(3.5)};
  double theta_rad{Deg(3.5)};
  double elevator_rad{Deg(0.5)};  ///< i_H,trim
  double aileron_rad{0.0};
  double rudder_rad{0.0};
  double thrust_kgf{600.0};
};

/// Absolute actuator limits. Surfaces in radians, throttle as a fraction of maximum thrust.
struct ActuatorLimits {
  double elevator_min_rad{Deg(-20)}, elevator_max_rad{Deg(20)};
  double aileron_min_rad{Deg(-20)}, aileron_max_rad{Deg(20)};
  double rudder_min_rad{Deg(-25)}, rudder_max_rad{Deg(25)};
  double throttle_min{0.0}, throttle_max{1.0};
};

/// Non-dimensional stability derivatives (per radian; rate derivatives per non-dimensional rate).
struct AeroDerivatives {
  double cd_parasite{0.025}, oswald{0.77};
  double cl_alpha{4.44}, cm_alpha{-0.683}, cm_alpha_dot{-4.36}, cm_q{-9.96};
  double cl_de{0.355}, cm_de{-0.923};
  double cy_beta{-0.564}, cy_dr{0.157};
  double cl_beta{-0.074}, cl_p{-0.410}, cl_r{0.107}, cl_da{-0.134}, cl_dr{0.0107};
  double cn_beta{0.071}, cn_p{-0.0575}, cn_r{-0.125}, cn_da{0.0035}, cn_dr{-0.072};
};

/// Mass and geometry (SI).
struct AirframeGeometry {
  double mass_kg{2750.0 * 0.45359237};
  double wing_area_m2{184.0 * kFtToM * kFtToM};
  double span_m{33.4 * kFtToM};
  double chord_m{5.7 * kFtToM};
  double ixx_kgm2{1048.0 * 1.35581795}, iyy_kgm2{3000.0 * 1.35581795},
      izz_kgm2{3530.0 * 1.35581795};
  double thrust_max_kgf{1000.0};
};

using Mat4 = Eigen::Matrix4d;
using Mat42 = Eigen::Matrix<double, 4, 2>;
using Mat5 = Eigen::Matrix<double, 5, 5>;
using Mat52 = Eigen::Matrix<double, 5, 2>;
using Vec4 = Eigen::Vector4d;
using Vec5 = Eigen::Matrix<double, 5, 1>;

/// The plant: continuous matrices (deviations from trim), trim and limits. Immutable.
struct AirframeParams {
  Trim trim;
  ActuatorLimits limits;
  Mat4 a_lon{Mat4::Zero()};    ///< x = [dV m/s, dalpha rad, q rad/s, dtheta rad]
  Mat42 b_lon{Mat42::Zero()};  ///< u = [d_elevator rad, d_throttle fraction]
  Mat5 a_lat{Mat5::Zero()};    ///< x = [beta rad, p rad/s, r rad/s, phi rad, psi rad]
  Mat52 b_lat{Mat52::Zero()};  ///< u = [d_aileron rad, d_rudder rad]
  double throttle_trim{0.6};   ///< trim throttle fraction (trim thrust / max thrust)
  std::string source;          ///< where the matrices came from
};

/// Builds the dimensional matrices from non-dimensional derivatives at the trim condition
/// (Nelson, Flight Stability and Automatic Control, 2nd ed., Tables 4.2 and 5.1 forms).
[[nodiscard]] AirframeParams BuildFromDerivatives(const AeroDerivatives& d,
                                                  const AirframeGeometry& g, const Trim& trim,
                                                  const ActuatorLimits& limits);

/// The default model: Navion-class derivatives (docs/MODEL.md) at the paper's Table 1 trim.
[[nodiscard]] AirframeParams DefaultAirframe();

/// Per-aircraft state. Heading psi is stored absolute and unwrapped (psi does not feed back
/// into the linear dynamics, so an offset changes nothing but the navigation).
struct AircraftState {
  Vec4 lon{Vec4::Zero()};
  Vec5 lat{Vec5::Zero()};
  Vec3 pos_ned_m{Vec3::Zero()};
};

/// Control surface and throttle deviations from trim, after saturation.
struct ActuatorCommand {
  double elevator_rad{0}, throttle{0}, aileron_rad{0}, rudder_rad{0};
};

/// Absolute flight quantities derived from a state.
struct FlightCondition {
  double speed_mps, alpha_rad, theta_rad, gamma_rad, phi_rad, psi_rad, beta_rad, course_rad;
  double cos_gamma;  ///< cos(gamma_rad), kept for the load factor
  Vec3 vel_ned_mps;
  double altitude_m;
};
[[nodiscard]] FlightCondition Condition(const AirframeParams& p, const AircraftState& s);

/// Discretised plant for one time step, shared read-only by every aircraft and thread.
struct DiscreteAirframe {
  double dt_s{0};
  Mat4 phi_lon;
  Mat42 gamma_lon;
  Mat5 phi_lat;
  Mat52 gamma_lat;
};
[[nodiscard]] DiscreteAirframe Discretise(const AirframeParams& p, double dt_s);

/// Saturates a command (deviations) to the absolute limits. Sets *saturated when any input
/// was clipped.
[[nodiscard]] ActuatorCommand Saturate(const AirframeParams& p, const ActuatorCommand& u,
                                       bool* saturated);

/// One exact ZOH step of the linear dynamics, then trapezoidal navigation of the NED position
/// with the nonlinear kinematics (speed, flight-path angle, course). Pure.
[[nodiscard]] AircraftState StepAirframe(const AirframeParams& p, const DiscreteAirframe& d,
                                         const AircraftState& s, const ActuatorCommand& u);

/// The same step when the caller already holds the state's flight condition `fs`; writes the
/// new state's condition to `fn` (one trigonometric evaluation per step instead of two).
[[nodiscard]] AircraftState StepAirframe(const AirframeParams& p, const DiscreteAirframe& d,
                                         const AircraftState& s, const FlightCondition& fs,
                                         const ActuatorCommand& u, FlightCondition* fn);

/// Continuous-time state derivatives (for load factor and tests).
void Derivatives(const AirframeParams& p, const AircraftState& s, const ActuatorCommand& u,
                 Vec4* lon_dot, Vec5* lat_dot);

}  // namespace wingman
