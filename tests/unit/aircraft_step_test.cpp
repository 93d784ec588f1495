// StepAircraft (the simulator's fused per-aircraft step) against the public laws it is made
// of, bit for bit at every step: a guard for optimisations of the hot path that is stricter
// than the reference metrics (which only see peaks and sums).

#include <gtest/gtest.h>

#include <cmath>

#include "wingman/config.h"
#include "wingman/sim.h"

namespace wingman {
namespace {

// The same step from the public functions, the way Simulate composed them before
// StepAircraft existed.
struct Reference {
  AircraftState x;
  AutopilotMemory autopilot;
  InnerLoopMemory inner;
};

void ExpectSame(const PidMemory& a, const PidMemory& b) {
  EXPECT_EQ(a.integral, b.integral);
  EXPECT_EQ(a.filtered_derivative, b.filtered_derivative);
  EXPECT_EQ(a.last_error, b.last_error);
  EXPECT_EQ(a.primed, b.primed);
}

TEST(AircraftStep, IsBitIdenticalToItsParts) {
  const ScenarioSpec s =
      LoadScenarioFile(std::string(WINGMAN_SOURCE_DIR) + "/configs/paper/pid-formation.yaml");
  const PreparedPlant plant = Prepare(s);
  const AirframeParams& p = s.airframe;
  const double dt = s.dt_s;

  AircraftLoop a;
  a.x.pos_ned_m = Vec3(10, -20, -3048);
  a.x.lat[4] = Deg(20);
  a.f = Condition(p, a.x);
  Reference r{a.x, {}, {}};

  // A hard turn and climb (saturating the bank and the vertical speed), then an altitude
  // capture, a speed change and a sideslip, with a bank offset and a wind drift.
  ManoeuvreCommand turn;
  turn.mode = FlightMode::kHeadingVariableAltitude;
  turn.heading_rad = Deg(200);
  turn.turn = TurnDirection::kLeft;
  turn.vertical_speed_mps = 6;
  ManoeuvreCommand capture;
  capture.mode = FlightMode::kReachAltitude;
  capture.altitude_m = 3000;
  ManoeuvreCommand speed;
  speed.mode = FlightMode::kSpeedConstantAltitude;
  speed.speed_mps = p.trim.speed_mps + 12;
  ManoeuvreCommand sideslip;
  sideslip.mode = FlightMode::kSideslipConstantAltitude;
  sideslip.sideslip_rad = Deg(4);
  AutopilotTargets t = HoldCurrent(p, a.x);
  const Vec3 drift(3.0, -1.5, 0.2);
  long saturated = 0;
  for (int k = 0; k < 6000; ++k) {
    if (k == 0) t = ApplyCommand(p, a.x, t, turn);
    if (k == 2000) t = ApplyCommand(p, a.x, t, capture);
    if (k == 3500) t = ApplyCommand(p, a.x, t, speed);
    if (k == 4500) t = ApplyCommand(p, a.x, t, sideslip);
    const double bank_offset = k > 1000 ? Deg(3) * std::sin(0.01 * k) : 0.0;

    const AutopilotStep ap = UpdateAutopilot(p, s.autopilot, r.autopilot, r.x, t, dt, bank_offset);
    const InnerLoopStep il = UpdateInnerLoops(p, plant.gains, r.inner, r.x, ap.output, dt);
    Vec4 lon_dot;
    Vec5 lat_dot;
    Derivatives(p, r.x, il.command, &lon_dot, &lat_dot);
    const FlightCondition f = Condition(p, r.x);
    const double cg = f.cos_gamma;
    const double nz = math::Hypot(f.speed_mps * (lat_dot[4] + lat_dot[0]) * cg,
                                  f.speed_mps * (lon_dot[3] - lon_dot[1]) + kG0 * cg) /
                      kG0;
    r.x = StepAirframe(p, plant.discrete, r.x, il.command);
    r.x.pos_ned_m += dt * drift;
    r.autopilot = ap.memory;
    r.inner = il.memory;

    const AircraftStepMetrics m =
        StepAircraft(s, plant, s.autopilot, t, bank_offset, drift, true, &a);
    ASSERT_TRUE(m.inside) << "step " << k;
    EXPECT_EQ(m.bank_rad, std::abs(f.phi_rad));
    EXPECT_EQ(m.load_factor, nz) << "step " << k;
    EXPECT_EQ(m.saturated, il.saturated);
    saturated += m.saturated;
    EXPECT_EQ(a.ap.theta_rad, ap.output.theta_rad);
    EXPECT_EQ(a.ap.phi_rad, ap.output.phi_rad);
    EXPECT_EQ(a.ap.speed_mps, ap.output.speed_mps);
    EXPECT_EQ(a.u.elevator_rad, il.command.elevator_rad);
    EXPECT_EQ(a.u.throttle, il.command.throttle);
    EXPECT_EQ(a.u.aileron_rad, il.command.aileron_rad);
    EXPECT_EQ(a.u.rudder_rad, il.command.rudder_rad);
    ExpectSame(a.autopilot.altitude, r.autopilot.altitude);
    ExpectSame(a.autopilot.vertical_speed, r.autopilot.vertical_speed);
    ExpectSame(a.autopilot.heading, r.autopilot.heading);
    EXPECT_EQ(a.inner.int_theta, r.inner.int_theta);
    EXPECT_EQ(a.inner.int_speed, r.inner.int_speed);
    EXPECT_EQ(a.inner.int_beta, r.inner.int_beta);
    EXPECT_EQ(a.inner.int_phi, r.inner.int_phi);
    for (int i = 0; i < 4; ++i) ASSERT_EQ(a.x.lon[i], r.x.lon[i]) << "step " << k;
    for (int i = 0; i < 5; ++i) ASSERT_EQ(a.x.lat[i], r.x.lat[i]) << "step " << k;
    for (int i = 0; i < 3; ++i) ASSERT_EQ(a.x.pos_ned_m[i], r.x.pos_ned_m[i]) << "step " << k;
    // The kept flight condition is the state's.
    const FlightCondition fn = Condition(p, a.x);
    ASSERT_EQ(a.f.vel_ned_mps, fn.vel_ned_mps);
    ASSERT_EQ(a.f.altitude_m, fn.altitude_m);
    ASSERT_EQ(a.f.cos_gamma, fn.cos_gamma);
  }
  EXPECT_GT(saturated, 0) << "the flight should clip an actuator somewhere";
}

TEST(AircraftStep, ReportsLeavingTheEnvelopeAndDoesNotAdvanceWhenAsked) {
  ScenarioSpec s =
      LoadScenarioFile(std::string(WINGMAN_SOURCE_DIR) + "/configs/paper/pid-formation.yaml");
  const PreparedPlant plant = Prepare(s);
  AircraftLoop a;
  a.x.pos_ned_m.z() = -3048;
  a.f = Condition(s.airframe, a.x);
  const AutopilotTargets t = HoldCurrent(s.airframe, a.x);
  const AircraftState before = a.x;
  EXPECT_TRUE(StepAircraft(s, plant, s.autopilot, t, 0.0, Vec3::Zero(), false, &a).inside);
  EXPECT_EQ(a.x.pos_ned_m, before.pos_ned_m);
  s.envelope.speed_deviation_mps = -1;  // nothing is inside
  EXPECT_FALSE(StepAircraft(s, plant, s.autopilot, t, 0.0, Vec3::Zero(), true, &a).inside);
  EXPECT_NE(a.x.pos_ned_m, before.pos_ned_m);
}

}  // namespace
}  // namespace wingman
