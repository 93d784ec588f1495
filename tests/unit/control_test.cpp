#include "wingman/control.h"

#include <gtest/gtest.h>

#include <bit>
#include <cmath>
#include <cstdint>
#include <iomanip>
#include <vector>

#include "fly.h"

namespace wingman {
namespace {

using test::Measure;
using test::Series;

TEST(Pid, ProportionalIntegralDerivativeTerms) {
  PidGains g{2.0, 0.5, 0.1, 0.0, -100, 100};
  PidStep s = UpdatePid(g, PidMemory{}, 1.0, 0.1);
  // First call: no derivative kick, integral of one step.
  EXPECT_DOUBLE_EQ(s.output, 2.0 * 1.0 + 0.5 * 0.1);
  s = UpdatePid(g, s.memory, 2.0, 0.1);
  // Unfiltered derivative (filter 0): (2 - 1) / 0.1 = 10.
  EXPECT_NEAR(s.output, 2.0 * 2.0 + 0.5 * 0.3 + 0.1 * 10.0, 1e-12);
}

TEST(Pid, DerivativeFilterSmoothsAStep) {
  PidGains g{0.0, 0.0, 1.0, 0.5, -1e9, 1e9};
  PidStep s = UpdatePid(g, PidMemory{}, 0.0, 0.01);
  s = UpdatePid(g, s.memory, 1.0, 0.01);
  // Raw derivative 100; the first-order filter passes dt / (tau + dt) of it.
  EXPECT_NEAR(s.output, 100.0 * 0.01 / 0.51, 1e-9);
}

TEST(Pid, AntiWindupFreezesIntegralWhileSaturated) {
  PidGains g{1.0, 1.0, 0.0, 0.05, -1.0, 1.0};
  PidMemory m;
  for (int i = 0; i < 1000; ++i) {
    const PidStep s = UpdatePid(g, m, 5.0, 0.01);
    EXPECT_LE(s.output, 1.0);
    m = s.memory;
  }
  // Without anti-windup the integral would be 50; conditional integration keeps it at zero
  // because the proportional term alone saturates.
  EXPECT_NEAR(m.integral, 0.0, 1e-12);
  // So the output leaves saturation as soon as the error changes sign.
  EXPECT_LT(UpdatePid(g, m, -0.5, 0.01).output, 0.0);
}

// Requirements are the numbers next to each assertion; measured values are in docs/MODEL.md.
TEST(InnerLoops, PitchAttitudeStep) {
  AutopilotOutput ap;
  ap.theta_rad = Deg(2);
  const test::Flight f = test::FlyInnerLoops(ap, 10);
  const auto r = Measure(f.t, Series(f, [](auto& x) { return ToDeg(x.lon[3]); }), 0, 2, 0.1);
  EXPECT_LE(r.overshoot, 0.20);           // overshoot at most 20 %
  EXPECT_LE(r.settling_s, 3.0);           // within 5 % in 3 s
  EXPECT_LE(r.rise_s, 1.0);               // 90 % in 1 s
  EXPECT_NEAR(r.final_value, 2.0, 0.02);  // steady-state error below 1 %
}

TEST(InnerLoops, SpeedStep) {
  AutopilotOutput ap;
  ap.speed_mps = 5;
  const test::Flight f = test::FlyInnerLoops(ap, 30);
  const auto r = Measure(f.t, Series(f, [](auto& x) { return x.lon[0]; }), 0, 5, 0.25);
  EXPECT_LE(r.overshoot, 0.10);  // at most 10 %
  EXPECT_LE(r.settling_s, 5.0);  // within 5 % in 5 s
  EXPECT_NEAR(r.final_value, 5.0, 0.05);
}

TEST(InnerLoops, BankStepIsCoordinated) {
  AutopilotOutput ap;
  ap.phi_rad = Deg(20);
  const test::Flight f = test::FlyInnerLoops(ap, 10);
  const auto r = Measure(f.t, Series(f, [](auto& x) { return ToDeg(x.lat[3]); }), 0, 20, 1);
  EXPECT_LE(r.overshoot, 0.15);  // at most 15 %
  EXPECT_LE(r.settling_s, 2.5);  // within 5 % in 2.5 s
  double beta_max = 0;
  for (const auto& x : f.x) beta_max = std::max(beta_max, std::abs(x.lat[0]));
  EXPECT_LE(ToDeg(beta_max), 1.0);  // |beta| at most 1 deg while rolling into the bank
}

TEST(InnerLoops, SideslipStep) {
  AutopilotOutput ap;
  ap.beta_rad = Deg(2);
  const test::Flight f = test::FlyInnerLoops(ap, 10);
  const auto r = Measure(f.t, Series(f, [](auto& x) { return ToDeg(x.lat[0]); }), 0, 2, 0.1);
  EXPECT_LE(r.settling_s, 1.0);  // within 5 % in 1 s
  EXPECT_LE(r.overshoot, 0.10);
}

TEST(InnerLoops, IntegratorsDoNotWindUpAgainstSaturation) {
  // An unreachable speed command saturates the throttle; the integrator must not grow.
  AutopilotOutput ap;
  ap.speed_mps = 60;
  const test::Flight f = test::FlyInnerLoops(ap, 5);
  EXPECT_TRUE(f.saturated.back());
  InnerLoopMemory m;
  AircraftState x;
  const auto& pl = test::DefaultPlant();
  for (int k = 0; k < 500; ++k) {
    const InnerLoopStep s = UpdateInnerLoops(pl.p, pl.g, m, x, ap, 0.01);
    m = s.memory;
    x = StepAirframe(pl.p, pl.d, x, s.command);
  }
  EXPECT_EQ(m.int_speed, 0.0);
}

TEST(Autopilot, AltitudeCapture) {
  const double h0 = DefaultAirframe().trim.altitude_m;
  ManoeuvreCommand c;
  c.mode = FlightMode::kReachAltitude;
  c.altitude_m = h0 + 100;
  const test::Flight f = test::FlyCommand(c, 80);
  const auto h = Series(f, [](auto& x) { return -x.pos_ned_m.z(); });
  const auto r = Measure(f.t, h, h0, h0 + 100, 2.0);
  EXPECT_LE(r.overshoot, 0.05);   // at most 5 m over
  EXPECT_LE(r.settling_s, 30.0);  // within 2 m in 30 s
  for (std::size_t i = 1; i < h.size(); ++i) {
    EXPECT_LE((h[i] - h[i - 1]) / 0.01, 5.08 + 0.25);  // the 1000 ft/min limit holds
  }
}

TEST(Autopilot, VerticalSpeedHold) {
  ManoeuvreCommand c;
  c.mode = FlightMode::kReachVerticalSpeed;
  c.vertical_speed_mps = 2;
  const test::Flight f = test::FlyCommand(c, 60);
  std::vector<double> t, vs;
  for (std::size_t i = 1; i < f.x.size(); ++i) {
    t.push_back(f.t[i]);
    vs.push_back((f.x[i - 1].pos_ned_m.z() - f.x[i].pos_ned_m.z()) / 0.01);
  }
  const auto r = Measure(t, vs, 0, 2, 0.1);
  EXPECT_LE(r.settling_s, 12.0);  // within 0.1 m/s in 12 s
  EXPECT_LE(r.overshoot, 0.10);
}

TEST(Autopilot, HeadingChangeIsACoordinatedTurn) {
  ManoeuvreCommand c;
  c.mode = FlightMode::kHeadingConstantAltitude;
  c.heading_rad = Deg(90);
  const test::Flight f = test::FlyCommand(c, 80);
  const auto r = Measure(f.t, Series(f, [](auto& x) { return ToDeg(x.lat[4]); }), 0, 90, 1.0);
  EXPECT_LE(r.settling_s, 45.0);  // within 1 deg in 45 s
  EXPECT_LE(r.overshoot, 0.02);   // at most 1.8 deg past
  double beta_max = 0, bank_max = 0, dh_max = 0;
  const double h0 = f.x.front().pos_ned_m.z();
  for (const auto& x : f.x) {
    beta_max = std::max(beta_max, std::abs(x.lat[0]));
    bank_max = std::max(bank_max, std::abs(x.lat[3]));
    dh_max = std::max(dh_max, std::abs(x.pos_ned_m.z() - h0));
  }
  EXPECT_LE(ToDeg(beta_max), 0.75);        // coordinated: |beta| at most 0.75 deg
  EXPECT_LE(ToDeg(bank_max), 30.0 + 2.5);  // the 30 deg bank limit, overshoot below 2.5
  EXPECT_LE(dh_max, 5.0);                  // constant altitude within 5 m
}

TEST(Autopilot, TurnDirectionIsHonoured) {
  for (TurnDirection dir : {TurnDirection::kLeft, TurnDirection::kRight}) {
    ManoeuvreCommand c;
    c.mode = FlightMode::kHeadingConstantAltitude;
    c.heading_rad = Deg(180);
    c.turn = dir;
    const test::Flight f = test::FlyCommand(c, 100);
    const double psi_end = ToDeg(f.x.back().lat[4]);
    const double east_max = [&] {
      double e = 0;
      for (const auto& x : f.x) e = std::abs(x.pos_ned_m.y()) > std::abs(e) ? x.pos_ned_m.y() : e;
      return e;
    }();
    if (dir == TurnDirection::kRight) {
      EXPECT_NEAR(psi_end, 180.0, 1.0);
      EXPECT_GT(east_max, 1000.0);  // a right turn from north swings east
    } else {
      EXPECT_NEAR(psi_end, -180.0, 1.0);
      EXPECT_LT(east_max, -1000.0);
    }
  }
}

TEST(Autopilot, SpeedAndSideslipModes) {
  ManoeuvreCommand c;
  c.mode = FlightMode::kSpeedConstantAltitude;
  c.speed_mps = DefaultAirframe().trim.speed_mps + 10;
  test::Flight f = test::FlyCommand(c, 60);
  auto r = Measure(f.t, Series(f, [](auto& x) { return x.lon[0]; }), 0, 10, 0.5);
  EXPECT_LE(r.settling_s, 6.0);                                           // within 0.5 m/s in 6 s
  EXPECT_NEAR(f.x.back().pos_ned_m.z(), f.x.front().pos_ned_m.z(), 3.0);  // altitude held

  c = ManoeuvreCommand{};
  c.mode = FlightMode::kSideslipConstantAltitude;
  c.sideslip_rad = Deg(3);
  f = test::FlyCommand(c, 30);
  r = Measure(f.t, Series(f, [](auto& x) { return ToDeg(x.lat[0]); }), 0, 3, 0.15);
  EXPECT_LE(r.settling_s, 1.5);  // within 5 % in 1.5 s
  // Heading held within 5 deg: the P heading loop needs an error to bank against the side force.
  EXPECT_NEAR(ToDeg(f.x.back().lat[4]), 0.0, 5.0);
}

TEST(FlightModes, EveryModeSetsItsChannels) {
  const AirframeParams p = DefaultAirframe();
  AircraftState x;
  x.pos_ned_m.z() = -3000;
  x.lat[4] = Deg(10);
  const AutopilotTargets hold = HoldCurrent(p, x);
  for (int i = 0; i < kFlightModeCount; ++i) {
    ManoeuvreCommand c;
    c.mode = static_cast<FlightMode>(i);
    c.altitude_m = 3500;
    c.vertical_speed_mps = -3;
    c.heading_rad = Deg(100);
    c.sideslip_rad = Deg(4);
    c.speed_mps = 95;
    const AutopilotTargets t = ApplyCommand(p, x, hold, c);
    const std::string name(FlightModeName(c.mode));
    FlightMode parsed;
    ASSERT_TRUE(ParseFlightMode(name, &parsed));
    EXPECT_EQ(parsed, c.mode);
    const bool variable =
        name.find("variable") != std::string::npos || c.mode == FlightMode::kReachVerticalSpeed;
    EXPECT_EQ(t.hold_altitude, !variable) << name;
    if (variable) {
      EXPECT_EQ(t.vertical_speed_mps, -3) << name;
    }
    if (c.mode == FlightMode::kReachAltitude) {
      EXPECT_EQ(t.altitude_m, 3500);
    } else if (!variable) {
      EXPECT_EQ(t.altitude_m, 3000) << name;  // constant altitude: the present one
    }
    const bool heading = name.rfind("heading", 0) == 0;
    EXPECT_NEAR(t.heading_rad, heading ? Deg(100) : Deg(10), 1e-12) << name;
    EXPECT_EQ(t.sideslip_rad, name.rfind("sideslip", 0) == 0 ? Deg(4) : 0.0) << name;
    EXPECT_EQ(t.speed_mps, name.rfind("speed", 0) == 0 ? 95 : hold.speed_mps) << name;
  }
  FlightMode m;
  EXPECT_FALSE(ParseFlightMode("barrel_roll", &m));
}

}  // namespace
}  // namespace wingman

// WrapPi's one-turn shortcut (pi < |a| < 9: a -+ 2 pi) is remainder's result bit for bit, at
// the shortcut's edges and across many turns.
TEST(Math, WrapPiIsRemaindersResultBitForBit) {
  constexpr double kPi = 3.14159265358979323846;
  auto reference = [&](double a) {
    if (std::fabs(a) < kPi) return a;
    double w = std::remainder(a, 2.0 * kPi);
    if (w <= -kPi) w += 2.0 * kPi;
    return w;
  };
  std::vector<double> angles;
  for (double edge : {kPi, 6.0, 2.0 * kPi, wingman::math::kOneTurn, 3.0 * kPi}) {
    double a = edge;
    for (int k = 0; k < 4; ++k) a = std::nextafter(a, 0.0);
    for (int k = 0; k < 9; ++k, a = std::nextafter(a, 100.0)) {
      angles.push_back(a);
      angles.push_back(-a);
    }
  }
  for (int k = -4000; k <= 4000; ++k) angles.push_back(k * 0.00731 + 1e-3 * std::sin(k));
  int shortcut = 0;
  for (double a : angles) {
    ASSERT_EQ(std::bit_cast<std::uint64_t>(wingman::WrapPi(a)),
              std::bit_cast<std::uint64_t>(reference(a)))
        << std::setprecision(17) << a;
    shortcut += std::fabs(a) > kPi && std::fabs(a) < wingman::math::kOneTurn;
  }
  EXPECT_GT(shortcut, 1500);
}
