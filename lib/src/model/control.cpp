#include "wingman/control.h"

#include <array>

#include "model/plant.h"
#include "wingman/linalg.h"

namespace wingman {

PidStep UpdatePid(const PidGains& g, const PidMemory& m, double error, double dt_s) {
  return laws::UpdatePid(g, m, error, dt_s);
}

namespace {

Eigen::MatrixXd Diag(const Eigen::VectorXd& v) { return v.asDiagonal(); }

}  // namespace

InnerLoopGains DesignInnerLoops(const AirframeParams& p, const InnerLoopWeights& w) {
  InnerLoopGains g;
  {  // Elevator LQR on [alpha, q, theta] plus the integral of the pitch error.
    Eigen::MatrixXd a = Eigen::MatrixXd::Zero(4, 4), b = Eigen::MatrixXd::Zero(4, 1);
    a.topLeftCorner(3, 3) = p.a_lon.block<3, 3>(1, 1);
    a(3, 2) = 1.0;
    b.topRows(3) = p.b_lon.block<3, 1>(1, 0);
    const Eigen::MatrixXd q = Diag(w.q_elevator), r = Eigen::MatrixXd::Constant(1, 1, w.r_elevator);
    g.elevator = {"elevator",     "alpha,q,theta-theta_cmd,int(theta-theta_cmd)", a, b, q, r,
                  Lqr(a, b, q, r)};
    g.k_elevator = g.elevator.k;
  }
  {  // Throttle LQR on V plus the integral of the speed error.
    Eigen::MatrixXd a = Eigen::MatrixXd::Zero(2, 2), b = Eigen::MatrixXd::Zero(2, 1);
    a(0, 0) = p.a_lon(0, 0);
    a(1, 0) = 1.0;
    b(0, 0) = p.b_lon(0, 1);
    const Eigen::MatrixXd q = Diag(w.q_throttle), r = Eigen::MatrixXd::Constant(1, 1, w.r_throttle);
    g.throttle = {"throttle", "V-V_cmd,int(V-V_cmd)", a, b, q, r, Lqr(a, b, q, r)};
    g.k_throttle = g.throttle.k;
  }
  {  // Aileron + rudder together on [beta, p, r, phi] augmented with int(beta), int(phi).
    Eigen::MatrixXd a = Eigen::MatrixXd::Zero(6, 6), b = Eigen::MatrixXd::Zero(6, 2);
    a.topLeftCorner(4, 4) = p.a_lat.topLeftCorner<4, 4>();
    a(4, 0) = 1.0;
    a(5, 3) = 1.0;
    b.topRows(4) = p.b_lat.topRows<4>();
    const Eigen::MatrixXd q = Diag(w.q_lateral), r = Diag(w.r_lateral);
    g.lateral = {"lateral",
                 "beta-beta_cmd,p,r,phi-phi_cmd,int(beta-beta_cmd),int(phi-phi_cmd)",
                 a,
                 b,
                 q,
                 r,
                 Lqr(a, b, q, r)};
    g.k_lateral = g.lateral.k;
  }
  return g;
}

InnerLoopStep UpdateInnerLoops(const AirframeParams& p, const InnerLoopGains& g,
                               const InnerLoopMemory& m, const AircraftState& s,
                               const AutopilotOutput& ap, double dt_s) {
  double integ[4] = {m.int_theta, m.int_speed, m.int_beta, m.int_phi};
  laws::Command<double> u;
  InnerLoopStep r;
  r.saturated = laws::StepInnerLoops(laws::MakePlant(p, nullptr, &g), integ, laws::ToLane(s),
                                     laws::ToLane(ap), dt_s, &u);
  r.command = laws::FromLane(u);
  r.memory = {integ[0], integ[1], integ[2], integ[3]};
  return r;
}

namespace {
constexpr std::array<std::string_view, kFlightModeCount> kModeNames = {"reach_altitude",
                                                                       "hold_altitude",
                                                                       "reach_vertical_speed",
                                                                       "heading_constant_altitude",
                                                                       "heading_variable_altitude",
                                                                       "sideslip_constant_altitude",
                                                                       "sideslip_variable_altitude",
                                                                       "speed_constant_altitude",
                                                                       "speed_variable_altitude"};
}  // namespace

std::string_view FlightModeName(FlightMode m) { return kModeNames[static_cast<int>(m)]; }

bool ParseFlightMode(std::string_view name, FlightMode* out) {
  for (int i = 0; i < kFlightModeCount; ++i) {
    if (kModeNames[i] == name) {
      *out = static_cast<FlightMode>(i);
      return true;
    }
  }
  return false;
}

AutopilotTargets HoldCurrent(const AirframeParams& p, const AircraftState& s) {
  AutopilotTargets t;
  t.hold_altitude = true;
  t.altitude_m = -s.pos_ned_m.z();
  t.heading_rad = s.lat[4];
  t.speed_mps = p.trim.speed_mps + s.lon[0];
  return t;
}

AutopilotTargets ApplyCommand(const AirframeParams& p, const AircraftState& s,
                              const AutopilotTargets& current, const ManoeuvreCommand& c) {
  (void)p;
  AutopilotTargets t = current;
  const double altitude_now = -s.pos_ned_m.z();
  auto constant_altitude = [&] {
    t.hold_altitude = true;
    t.altitude_m = altitude_now;
  };
  auto variable_altitude = [&] {
    t.hold_altitude = false;
    t.vertical_speed_mps = c.vertical_speed_mps;
  };
  auto heading = [&] {
    const double psi = s.lat[4];
    double delta = WrapPi(c.heading_rad - psi);  // (-pi, pi]
    if (c.turn == TurnDirection::kRight && delta < 0.0) delta += 2.0 * kPi;
    if (c.turn == TurnDirection::kLeft && delta > 0.0) delta -= 2.0 * kPi;
    t.heading_rad = psi + delta;
    t.sideslip_rad = 0.0;  // coordinated turns
  };
  switch (c.mode) {
    case FlightMode::kReachAltitude:
      t.hold_altitude = true;
      t.altitude_m = c.altitude_m;
      break;
    case FlightMode::kHoldAltitude:
      constant_altitude();
      break;
    case FlightMode::kReachVerticalSpeed:
      variable_altitude();
      break;
    case FlightMode::kHeadingConstantAltitude:
      heading();
      constant_altitude();
      break;
    case FlightMode::kHeadingVariableAltitude:
      heading();
      variable_altitude();
      break;
    case FlightMode::kSideslipConstantAltitude:
      t.sideslip_rad = c.sideslip_rad;
      constant_altitude();
      break;
    case FlightMode::kSideslipVariableAltitude:
      t.sideslip_rad = c.sideslip_rad;
      variable_altitude();
      break;
    case FlightMode::kSpeedConstantAltitude:
      t.speed_mps = c.speed_mps;
      constant_altitude();
      break;
    case FlightMode::kSpeedVariableAltitude:
      t.speed_mps = c.speed_mps;
      variable_altitude();
      break;
  }
  return t;
}

AutopilotStep UpdateAutopilot(const AirframeParams& p, const AutopilotGains& g,
                              const AutopilotMemory& m, const AircraftState& s,
                              const AutopilotTargets& t, double dt_s, double bank_offset_rad) {
  return UpdateAutopilot(p, g, m, s, Condition(p, s), t, dt_s, bank_offset_rad);
}

AutopilotStep UpdateAutopilot(const AirframeParams& p, const AutopilotGains& g,
                              const AutopilotMemory& m, const AircraftState& s,
                              const FlightCondition& f, const AutopilotTargets& t, double dt_s,
                              double bank_offset_rad) {
  const laws::Pid<double> gains[3] = {laws::ToLane(g.altitude, dt_s),
                                      laws::ToLane(g.vertical_speed, dt_s),
                                      laws::ToLane(g.heading, dt_s)};
  laws::PidMem<double> mem[3] = {laws::ToLane(m.altitude), laws::ToLane(m.vertical_speed),
                                 laws::ToLane(m.heading)};
  laws::ApOutput<double> out;
  laws::StepAutopilot(laws::MakePlant(p), gains, g.speed_limit_mps, mem, laws::ToLane(s),
                      laws::ToLane(f), laws::ToLane(t), dt_s, bank_offset_rad, &out);
  AutopilotStep r;
  r.output = laws::FromLane(out);
  r.memory = {laws::FromLane(mem[0]), laws::FromLane(mem[1]), laws::FromLane(mem[2])};
  return r;
}

}  // namespace wingman
