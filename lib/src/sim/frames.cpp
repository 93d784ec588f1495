// The plant, kinematics, dead reckoning, the leader frame, slots and follower fields.

#include "sim/frames.h"

#include <cmath>
#include <vector>

#include "wingman/math.h"

namespace wingman {

PreparedPlant Prepare(const ScenarioSpec& s) {
  CheckArithmetic();
  return {DesignInnerLoops(s.airframe, s.weights), Discretise(s.airframe, s.dt_s)};
}

Kinematics KinematicsOf(const AirframeParams& p, const AircraftState& x) {
  return KinematicsFrom(x, Condition(p, x));
}

Kinematics DeadReckoned(const Kinematics& k, double age_s, bool turning) {
  Kinematics out = k;
  const double omega = turning && k.speed_mps > 0 ? kG0 * math::Tan(k.phi_rad) / k.speed_mps : 0.0;
  if (omega == 0.0) {
    out.pos_ned_m = k.pos_ned_m + age_s * k.vel_ned_mps;
    return out;
  }
  // A coordinated turn at constant bank and speed: the heading and the horizontal velocity
  // turn at omega = g tan(phi) / V; the position follows the arc.
  const double a = omega * age_s, c = math::Cos(a), sn = math::Sin(a);
  const Vec3& v = k.vel_ned_mps;
  const Vec3 jv(-v.y(), v.x(), 0.0);  // v turned 90 deg to the right (positive omega)
  const Vec3 vh(v.x(), v.y(), 0.0);
  out.pos_ned_m =
      k.pos_ned_m + (sn / omega) * vh + ((1.0 - c) / omega) * jv + Vec3(0.0, 0.0, age_s * v.z());
  out.vel_ned_mps = c * vh + sn * jv + Vec3(0.0, 0.0, v.z());
  out.psi_rad = k.psi_rad + a;
  return out;
}

Eigen::Matrix3d ApfLeaderRotation(const ScenarioSpec& s, const Kinematics& l) {
  return LeaderRotation(l.psi_rad, l.theta_rad, l.phi_rad, AttitudeFrame(s));
}

Vec3 SlotPositionNed(const ScenarioSpec& s, const Kinematics& l, const Vec3& slot) {
  return SlotAt(l, ApfLeaderRotation(s, l), slot);
}

std::vector<int> AssignShapeSlots(const ScenarioSpec& s, const std::vector<Kinematics>& a,
                                  const FormationShape& shape) {
  const Kinematics& l = a[0];
  const Eigen::Matrix3d r = ApfLeaderRotation(s, l);
  std::vector<Vec3> from, to;
  for (std::size_t k = 0; k < shape.slots.size() && k + 1 < a.size(); ++k) {
    Vec3 x = r.transpose() * (a[k + 1].pos_ned_m - l.pos_ned_m);
    const Vec3& slot = shape.slots[k];
    Vec3 y(slot.x(), slot.y(), -slot.z());  // slots are (forward, right, up)
    if (s.apf.planar) x.z() = y.z() = 0.0;
    from.push_back(x);
    to.push_back(y);
  }
  return AssignSlots(from, to);
}

InstantFrame FrameOf(const ScenarioSpec& s, const Kinematics& leader, const FormationShape& shape) {
  return {ApfLeaderRotation(s, leader), MinFigureDist(shape)};
}

/// BuildFollowerField into `*out`, whose repulsors' storage is reused, from the instant's
/// frame.
void FieldInto(const ScenarioSpec& s, const std::vector<Kinematics>& a, int follower, double t,
               const FormationShape& shape, const InstantFrame& frame, Field* out) {
  const ApfSpec& apf = s.apf;
  const Kinematics& l = a[0];
  const Kinematics& me = a[follower];
  Field& f = *out;
  f.repulsors.clear();
  f.planar = apf.planar;
  f.origin_ned_m = l.pos_ned_m;
  f.rotation = frame.rotation;
  f.goal_ned_m = SlotAt(l, frame.rotation, shape.slots[follower - 1]);
  f.k_a = apf.k_a;
  f.law = apf.law;
  f.firas_min_distance_m = apf.firas_min_distance_m;
  const double range = s.world.sensing_range_m;
  auto distance = [&](const Vec3& c) {
    Vec3 d = c - me.pos_ned_m;
    if (apf.planar) d.z() = 0.0;
    return d.norm();
  };
  // eqs 20-21: aircraft repulsive radii from the perceiving follower's speed and the shape.
  const double mfd = frame.min_figure_dist_m;
  const double r_leader = RepulsiveRadius(apf.radius, apf.radius.r_min_leader_m,
                                          RMax(apf.radius, true, mfd), me.speed_mps);
  const double r_follower = RepulsiveRadius(apf.radius, apf.radius.r_min_follower_m,
                                            RMax(apf.radius, false, mfd), me.speed_mps);
  for (std::size_t j = 0; j < a.size(); ++j) {
    if (static_cast<int>(j) == follower) continue;
    const bool is_leader = j == 0;
    const double r0 = is_leader ? r_leader : r_follower;
    if (distance(a[j].pos_ned_m) - r0 > range) continue;
    f.repulsors.push_back({is_leader ? RepulsorKind::kLeader : RepulsorKind::kFollower,
                           a[j].pos_ned_m, r0, is_leader ? apf.leader : apf.follower});
  }
  for (const Obstacle& o : s.world.obstacles) {
    const Vec3 c = CentreAt(o, t);
    // Law variant (off at 0): a moving obstacle's radius from its time to contact.
    const double r0 = apf.time_to_contact_s > 0
                          ? ClosingSpeedRadius(o.repulsive_radius_m, o.radius_m, c - me.pos_ned_m,
                                               o.velocity_ned_mps - me.vel_ned_mps,
                                               apf.time_to_contact_s, apf.planar)
                          : o.repulsive_radius_m;
    if (distance(c) - r0 > range) continue;
    f.repulsors.push_back({RepulsorKind::kObstacle, c, r0, apf.obstacle});
  }
  for (const NoFlyZone& z : s.world.no_fly_zones) {
    const Vec3 c(z.centre_ne_m.x(), z.centre_ne_m.y(), me.pos_ned_m.z());
    if ((c - me.pos_ned_m).head<2>().norm() - z.repulsive_radius_m > range) continue;
    f.repulsors.push_back(
        {RepulsorKind::kNoFlyZone, c, z.repulsive_radius_m, apf.no_fly, z.floor_m, z.ceiling_m});
  }
}

Field BuildFollowerField(const ScenarioSpec& s, const std::vector<Kinematics>& a, int follower,
                         double t, const FormationShape& shape) {
  Field f;
  FieldInto(s, a, follower, t, shape, FrameOf(s, a[0], shape), &f);
  return f;
}

}  // namespace wingman
