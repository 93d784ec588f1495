#pragma once
/// Basic types, constants and angle helpers shared by every part of wingman.

#include <Eigen/Core>
#include <cmath>
#include <numbers>

#include "wingman/math.h"

namespace wingman {

using Vec2 = Eigen::Vector2d;
using Vec3 = Eigen::Vector3d;

inline constexpr double kPi = std::numbers::pi;
inline constexpr double kG0 = 9.80665;    ///< standard gravity, m/s^2
inline constexpr double kFtToM = 0.3048;  ///< feet to metres
inline constexpr double kDegToRad = kPi / 180.0;
inline constexpr double kRadToDeg = 180.0 / kPi;

[[nodiscard]] constexpr double Deg(double deg) { return deg * kDegToRad; }
[[nodiscard]] constexpr double ToDeg(double rad) { return rad * kRadToDeg; }

/// Wraps an angle to (-pi, pi].
[[nodiscard]] inline double WrapPi(double a_rad) { return math::WrapPi(a_rad); }

[[nodiscard]] inline double Clamp(double v, double lo, double hi) {
  return v < lo ? lo : (v > hi ? hi : v);
}

/// Rotation of a leader-frame (forward, right) vector into NED (north, east) by heading psi.
[[nodiscard]] inline Vec2 RotateToNed(double psi_rad, const Vec2& fr) {
  const double c = math::Cos(psi_rad), s = math::Sin(psi_rad);
  return {c * fr.x() - s * fr.y(), s * fr.x() + c * fr.y()};
}

/// Rotation of an NED (north, east) vector into a body-heading frame (forward, right).
[[nodiscard]] inline Vec2 RotateToHeading(double psi_rad, const Vec2& ne) {
  const double c = math::Cos(psi_rad), s = math::Sin(psi_rad);
  return {c * ne.x() + s * ne.y(), -s * ne.x() + c * ne.y()};
}

/// ISA troposphere density at a geometric altitude (valid below 11 km), kg/m^3.
[[nodiscard]] inline double IsaDensity(double altitude_m) {
  const double t = 288.15 - 0.0065 * altitude_m;
  return 1.225 * math::Pow(t / 288.15, 4.2558797);
}

}  // namespace wingman
