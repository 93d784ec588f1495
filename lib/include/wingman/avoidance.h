#pragma once
/// Predictive avoidance, a law variant of the APF (docs/MODEL.md, "Law variants"): each threat's
/// closest point of approach under constant velocity decides whether the follower must act
/// (the conflict test of NASA's DAIDALUS), and the velocity it then flies is the one nearest
/// the APF's eq 23 command that satisfies one ORCA half-space per threat (van den Berg, Guy,
/// Lin and Manocha, "Reciprocal n-body collision avoidance", 2011; the RVO2-3D library) and
/// eq 23's cap box, or the least violation of them when none does.

#include <cstddef>
#include <vector>

#include "wingman/apf.h"
#include "wingman/types.h"

namespace wingman {

/// The variant's parameters (`apf.predictive_avoidance`). Off when horizon_s is 0.
struct PredictiveAvoidanceSpec {
  double horizon_s{0};           ///< look-ahead T of the conflict test and ORCA's time horizon, s
  double buffer_m{10};           ///< added to an obstacle's radius
  bool aircraft{false};          ///< the leader and the other followers are threats too
  double aircraft_buffer_m{10};  ///< ... added to the collision distance for them
  double cap_scale{1};           ///< the velocity box is eq 23's caps times this
  bool turn{false};  ///< predict the follower's track turning with the formation (TurnedTrack)
  [[nodiscard]] bool On() const { return horizon_s > 0; }
};

/// Closest point of approach of two bodies at constant velocity.
struct ClosestApproach {
  double t_s{0};     ///< t* = -r.v / |v|^2 (0 when v = 0); negative when they separate
  double miss_m{0};  ///< d* = |r + v t*|
};
/// `r_m`: the threat's position relative to the follower; `v_mps`: its velocity relative to the
/// follower.
[[nodiscard]] ClosestApproach Cpa(const Vec3& r_m, const Vec3& v_mps);

/// True when the relative track enters the sphere of `radius_m` within (0, horizon_s) while
/// closing: t* > 0, d* < radius and the time of entry t* - sqrt(radius^2 - d*^2) / |v| below the
/// horizon (DAIDALUS's well-clear violation interval meeting the look-ahead; an entry at or
/// before 0 is a track already inside and closing). `r_m`, `v_mps` as Cpa's.
[[nodiscard]] bool InConflict(const Vec3& r_m, const Vec3& v_mps, double radius_m,
                              double horizon_s);

/// One encounter predicted with the follower's velocity turning about the down axis at
/// `omega_rps` (positive: to the right), as the formation's does in the leader's coordinated
/// turn, and the threat flying straight or, when it flies the formation, turning with it.
/// Over tau the follower moves tau k R(a) w (the chord of its arc: a = omega tau / 2, R(a) the
/// rotation by a about down, k = sin(a) / a on the horizontal components, 1 on the vertical),
/// so the distance at tau is that of a straight problem in which the threat is seen rotated by
/// -a and the velocities' horizontal parts are scaled by k (docs/MODEL.md, "Predictive
/// avoidance").
struct TurnedEncounter {
  double t_s{0};           ///< tau_c: when the relative track passes closest within (0, horizon]
  double miss_m{0};        ///< the least distance there
  bool conflict{false};    ///< closing and within the radius at some tau in (0, horizon]
  Vec3 r_m{Vec3::Zero()};  ///< the straight problem at tau_c: the threat's position
  Vec3 threat_vel_mps{Vec3::Zero()};  ///< ... and its velocity
  double scale{1};                    ///< k(tau_c), on the follower's horizontal velocity
};
/// The relative track is taken as the polyline through its exact positions at 16 equal steps of
/// the horizon (off the arc by at most omega |w| (horizon / 16)^2 / 8). `r_m`: the threat's
/// position relative to the follower; `threat_vel_mps`, `own_vel_mps`: their velocities; one
/// frame whose z is down.
[[nodiscard]] TurnedEncounter TurnedTrack(const Vec3& r_m, const Vec3& threat_vel_mps,
                                          bool threat_turns, const Vec3& own_vel_mps,
                                          double omega_rps, double radius_m, double horizon_s);

/// Whether a follower at `follower_ned_m` heading `psi_rad` could keep out of an obstacle's
/// sphere (`radius_m`, centre `obstacle_ned_m`, constant velocity `obstacle_vel_ned_mps`) over
/// `horizon_s` (infinity: ever) by flying one constant velocity: the leader's plus a command in
/// the box |u_k| <= cap_k of its heading frame (forward, right, down; down 0 when `planar`), as
/// eq 23 commands. The velocities that enter the sphere form a convex set (the velocity
/// obstacle), so one exists if and only if a corner of the box is outside it (InConflict false).
/// Already inside: false. What "avoidable at first detection" means for an obstacle contact.
[[nodiscard]] bool AvoidableByTheBox(const Vec3& follower_ned_m, double psi_rad,
                                     const Vec3& leader_vel_ned_mps, const Vec3& obstacle_ned_m,
                                     const Vec3& obstacle_vel_ned_mps, double radius_m,
                                     const Vec3& cap_mps, double horizon_s, bool planar);

/// The velocities v with (v - point) . normal >= 0 (|normal| = 1).
struct HalfSpace {
  Vec3 point{Vec3::Zero()};
  Vec3 normal{Vec3::UnitX()};
};

/// ORCA's half-space of permitted velocities against one threat. `p_m`: the threat's position
/// relative to the follower; `v_mps`: the follower's velocity relative to the threat; `radius_m`:
/// the combined radius; `horizon_s`: the velocity obstacle's truncation; `step_s`: the time in
/// which to leave a threat already within the radius (the command's hold); `velocity`: the
/// follower's velocity as the decision variable measures it (the point is velocity +
/// responsibility u, u the least change of v that leaves the velocity obstacle);
/// `responsibility`: 1 against a threat that does not avoid, 1/2 against one that does.
/// Vectors in one frame; `planar` ones have z = 0.
[[nodiscard]] HalfSpace OrcaHalfSpace(const Vec3& p_m, const Vec3& v_mps, double radius_m,
                                      double horizon_s, double step_s, const Vec3& velocity,
                                      double responsibility);

/// What the velocity-space solver found.
struct VelocityChoice {
  Vec3 velocity{Vec3::Zero()};
  bool feasible{true};      ///< every half-space and the box are satisfied
  double violation_mps{0};  ///< the largest half-space violation at `velocity` (0 when feasible)
};

/// Scratch storage of NearestVelocity, reused from call to call (no allocation once grown).
struct VelocityScratch {
  std::vector<HalfSpace> input, planes, projected;
};

/// The velocity nearest `preferred` (Euclidean) within every half-space and the box
/// |v_k| <= cap_k (x and y; z too, or z = 0 when `planar`), by RVO2's incremental linear
/// programs (Seidel's algorithm, the box's faces first, in a sphere around the box); when none
/// is feasible, the velocity in the box that minimises the largest violation of the half-spaces
/// (RVO2-3D's fourth program). Deterministic: the half-spaces are taken in their order.
[[nodiscard]] VelocityChoice NearestVelocity(const std::vector<HalfSpace>& half_spaces,
                                             const Vec3& preferred, const Vec3& cap_mps,
                                             bool planar, VelocityScratch* scratch);
[[nodiscard]] VelocityChoice NearestVelocity(const std::vector<HalfSpace>& half_spaces,
                                             const Vec3& preferred, const Vec3& cap_mps,
                                             bool planar);

/// One body the follower may have to avoid, NED.
struct Threat {
  Vec3 pos_ned_m{Vec3::Zero()};
  Vec3 vel_ned_mps{Vec3::Zero()};
  double radius_m{0};          ///< an obstacle's radius, an aircraft's collision distance
  double buffer_m{0};          ///< the margin kept beyond it
  double responsibility{1.0};  ///< 1: it does not avoid (an obstacle, the leader); 1/2: a follower
  bool turns{false};           ///< it flies the formation (the leader, a follower in formation)
};

/// What the variant did to one follower's command at one APF tick.
struct AvoidanceOutcome {
  int sensed{0};      ///< threats within the sensing range
  int conflicts{0};   ///< ... in conflict on the current or the APF's velocity
  bool acted{false};  ///< the command was replaced (conflicts > 0)
  bool feasible{true};
  double violation_mps{0};
};

/// The follower's state as the variant reads it (NED; heading for its frame).
struct FollowerState {
  Vec3 pos_ned_m{Vec3::Zero()};
  Vec3 vel_ned_mps{Vec3::Zero()};
  double psi_rad{0};
  double turn_rate_rps{0};  ///< the formation's turn rate (the leader's g tan(phi) / V), for `turn`
};

/// The variant on one follower's APF command (its forward, lateral and up velocities relative
/// to the leader, eq 23): the threats whose surface lies within `sensing_range_m` are sensed;
/// when one of them is in conflict (InConflict with its radius + buffer over the horizon) on the
/// follower's velocity now or on the velocity the command asks for, the command becomes
/// NearestVelocity of it under every sensed threat's OrcaHalfSpace, in the box of `v`'s caps
/// times `p.cap_scale`, in the follower's heading frame (horizontal only when `planar`).
/// Otherwise the command is left as it is, to the bit. With `p.turn` and a non-zero
/// `self.turn_rate_rps`, the test and the half-spaces are TurnedTrack's instead. `step_s`: the
/// APF period. Pure.
AvoidanceOutcome AvoidPredicted(const PredictiveAvoidanceSpec& p, const VelocityCommandGains& v,
                                bool planar, double step_s, double sensing_range_m,
                                const FollowerState& self, const Vec3& leader_vel_ned_mps,
                                const std::vector<Threat>& threats, ApfCommand* command,
                                VelocityScratch* scratch);

}  // namespace wingman
