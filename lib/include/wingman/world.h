#pragma once
/// The world the formation flies through: static and moving spheres and no-fly zones
/// (vertical cylinders). Immutable; positions at time t are pure functions of t.

#include <limits>
#include <string>
#include <vector>

#include "wingman/types.h"

namespace wingman {

/// A sphere moving with constant 3D velocity (zero for a static obstacle).
struct Obstacle {
  Vec3 centre_ned_m{Vec3::Zero()};  ///< at t = 0
  Vec3 velocity_ned_mps{Vec3::Zero()};
  double radius_m{10};            ///< physical radius R_obs
  double repulsive_radius_m{20};  ///< r0 = R_obs + toll (eqs 14-15)
  std::string name;               ///< as events and selectors name it (default `obstacles[i]`)
};

/// A no-fly zone: a vertical cylinder, distance measured horizontally, active between the
/// floor and the ceiling (altitudes, m).
struct NoFlyZone {
  Vec2 centre_ne_m{Vec2::Zero()};
  double radius_m{100};
  double repulsive_radius_m{200};
  double floor_m{-std::numeric_limits<double>::infinity()};
  double ceiling_m{std::numeric_limits<double>::infinity()};
  std::string name;  ///< as events and selectors name it (default `no_fly_zones[i]`)
};

struct World {
  std::vector<Obstacle> obstacles;
  std::vector<NoFlyZone> no_fly_zones;
  double sensing_range_m{std::numeric_limits<double>::infinity()};
};

/// The name events and clearances give object `i` of `w` ("" for -1). An unnamed object, or an
/// obstacle that joined the world during a run (a command) and is not in `w`, is named by its
/// index: `obstacles[i]`, `no_fly_zones[i]`.
[[nodiscard]] inline std::string ObjectName(const World& w, bool zone, int i) {
  if (i < 0) return "";
  const std::size_t k = static_cast<std::size_t>(i);
  const std::string name = zone                     ? w.no_fly_zones.at(k).name
                           : k < w.obstacles.size() ? w.obstacles[k].name
                                                    : "";
  return name.empty() ? (zone ? "no_fly_zones[" : "obstacles[") + std::to_string(i) + "]" : name;
}

[[nodiscard]] inline Vec3 CentreAt(const Obstacle& o, double t_s) {
  return o.centre_ned_m + t_s * o.velocity_ned_mps;
}

/// Distance from a point to the obstacle's surface (negative inside).
[[nodiscard]] inline double Clearance(const Obstacle& o, double t_s, const Vec3& p_ned) {
  return (p_ned - CentreAt(o, t_s)).norm() - o.radius_m;
}

/// Signed distance from a point to the solid cylinder (negative inside).
[[nodiscard]] inline double Clearance(const NoFlyZone& z, const Vec3& p_ned) {
  const double radial = (p_ned.head<2>() - z.centre_ne_m).norm() - z.radius_m;
  const double alt = -p_ned.z();
  const double vertical = alt > z.ceiling_m ? alt - z.ceiling_m
                          : alt < z.floor_m ? z.floor_m - alt
                                            : 0.0;
  if (vertical <= 0.0) return radial;
  if (radial <= 0.0) return vertical;
  return math::Hypot(radial, vertical);
}

}  // namespace wingman
