#pragma once
/// Private to wingman_core (lib/src/sim): what the flight shares with the public frame and
/// field functions of wingman/sim.h.

#include <vector>

#include "wingman/apf.h"
#include "wingman/sim.h"

namespace wingman {

inline Kinematics KinematicsFrom(const AircraftState& x, const FlightCondition& f) {
  return {x.pos_ned_m, f.vel_ned_mps, f.speed_mps, f.psi_rad, f.theta_rad, f.phi_rad};
}

/// Whether the APF's leader frame turns with the leader's attitude, not its heading alone.
inline bool AttitudeFrame(const ScenarioSpec& s) {
  return s.law == FormationLaw::kApf && !s.apf.planar && s.apf.body_frame;
}

// Slots are (forward, right, up); the leader frame is (forward, right, down).
inline Vec3 SlotAt(const Kinematics& l, const Eigen::Matrix3d& leader_rotation, const Vec3& slot) {
  return l.pos_ned_m + leader_rotation * Vec3(slot.x(), slot.y(), -slot.z());
}

/// What every follower's field of one instant shares (FieldInto): the leader frame's rotation
/// (ApfLeaderRotation) and the shape's least distance (MinFigureDist, eq 21).
struct InstantFrame {
  Eigen::Matrix3d rotation;
  double min_figure_dist_m;
};

InstantFrame FrameOf(const ScenarioSpec& s, const Kinematics& leader, const FormationShape& shape);

/// BuildFollowerField into `*out`, whose repulsors' storage is reused, from the instant's
/// frame.
void FieldInto(const ScenarioSpec& s, const std::vector<Kinematics>& a, int follower, double t,
               const FormationShape& shape, const InstantFrame& frame, Field* out);

}  // namespace wingman
