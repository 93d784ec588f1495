#pragma once
/// Artificial-potential-field guidance of paper Sects. VI-VIII: per-follower potentials in
/// the leader-centred frame (target attraction eq 13, Dang et al. repulsion eq 15 or Khatib's
/// FIRAS eq 14), the velocity-dependent repulsive radius (eqs 20-21), the leader-centred grid
/// with MATLAB-`gradient` differences, the descent direction rotated into the follower frame
/// (eq 22) and the velocity commands (eq 23).

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <vector>

#include "wingman/types.h"
#include "wingman/world.h"

namespace wingman {

enum class RepulsionLaw { kDang, kFiras };

/// Gains of one repulsive potential: K_r1, K_r2 (eq 15); FIRAS uses K_r1 as K_r (eq 14).
struct RepulsionGains {
  double k_r1{1.0};
  double k_r2{1.0};
};

enum class RepulsorKind { kLeader = 0, kFollower = 1, kObstacle = 2, kNoFlyZone = 3 };

/// One source of repulsion in a follower's field.
struct Repulsor {
  RepulsorKind kind{RepulsorKind::kObstacle};
  Vec3 centre_ned_m{Vec3::Zero()};  ///< for a no-fly zone, a point on its axis
  double r0_m{1.0};                 ///< repulsive radius: zero potential beyond it
  RepulsionGains gains;
  double floor_m{-1e300}, ceiling_m{1e300};  ///< no-fly zone altitude band
};

/// The potential field of one follower at one instant. Points are given in the leader frame
/// (forward, right, down), which `rotation` maps into NED around `origin_ned_m`.
struct Field {
  bool planar{true};  ///< 2D: distances measured horizontally, points at the leader's height
  Vec3 origin_ned_m{Vec3::Zero()};
  Eigen::Matrix3d rotation{Eigen::Matrix3d::Identity()};  ///< leader frame -> NED
  Vec3 goal_ned_m{Vec3::Zero()};
  double k_a{1.0};
  RepulsionLaw law{RepulsionLaw::kDang};
  double firas_min_distance_m{0.1};
  std::vector<Repulsor> repulsors;
};

/// The potential at a point split by source (eq 11: the total is the sum).
struct PotentialParts {
  double attraction{0}, vehicles{0}, obstacles{0}, no_fly{0};
  [[nodiscard]] double Total() const { return attraction + vehicles + obstacles + no_fly; }
};

/// eq 15 (Dang et al.) or eq 14 (FIRAS) as a function of the distance d to the repulsor.
[[nodiscard]] double RepulsivePotential(RepulsionLaw law, const RepulsionGains& g, double r0_m,
                                        double d_m, double firas_min_distance_m);
/// dU/dd of the same.
[[nodiscard]] double RepulsivePotentialSlope(RepulsionLaw law, const RepulsionGains& g, double r0_m,
                                             double d_m, double firas_min_distance_m);

/// Potential at a leader-frame point.
[[nodiscard]] PotentialParts PotentialAt(const Field& f, const Vec3& x_leader_m);
/// Exact gradient of the total potential at a leader-frame point, in the leader frame.
/// At zero distance from a repulsor (where the direction is undefined) that repulsor
/// contributes nothing: the minimum-norm element of its subdifferential.
[[nodiscard]] Vec3 AnalyticGradient(const Field& f, const Vec3& x_leader_m);

/// A leader-centred grid: 2D square or 3D parallelepiped of equidistant points.
struct GridSpec {
  bool planar{true};
  double half_extent_xy_m{200};  ///< forward and right: [-h, +h]
  double half_extent_z_m{60};    ///< down (3D only)
  double spacing_m{2};
};

/// Point counts per axis (odd, symmetric about the leader; z count 1 when planar).
struct GridSize {
  int nx, ny, nz;
  [[nodiscard]] long Count() const { return static_cast<long>(nx) * ny * nz; }
};
[[nodiscard]] GridSize SizeOf(const GridSpec& g);
/// Leader-frame coordinates of grid point (i, j, k).
[[nodiscard]] Vec3 GridPoint(const GridSpec& g, const GridSize& n, int i, int j, int k);
/// Index of the grid point nearest to a leader-frame position (clamped to the grid).
[[nodiscard]] Eigen::Vector3i NearestIndex(const GridSpec& g, const GridSize& n,
                                           const Vec3& x_leader_m);

/// The whole field on the grid (for plots and the paper's full-grid method); x fastest.
/// `parts` is empty unless asked for (plots need it, the solver only needs `total`).
struct FullField {
  GridSize size;
  std::vector<double> total;
  std::vector<PotentialParts> parts;
  [[nodiscard]] long Index(int i, int j, int k) const {
    return (static_cast<long>(k) * size.ny + j) * size.nx + i;
  }
};
/// Every value is bitwise PotentialAt's at that grid point (a test checks it): the points of
/// a row are evaluated together, SIMD where the target has it, with the same IEEE operations
/// in the same order, and only where a repulsor can reach them.
[[nodiscard]] FullField EvaluateFullField(const Field& f, const GridSpec& g,
                                          bool with_parts = true);

/// Gradient at grid index `at` with MATLAB `gradient` rules: central differences inside,
/// one-sided at the edges. From a full field, or from the stencil only (the potential at the
/// at most 7 points around `at`): both give the same bits.
[[nodiscard]] Vec3 GridGradient(const FullField& full, const GridSpec& g,
                                const Eigen::Vector3i& at);
[[nodiscard]] Vec3 StencilGradient(const Field& f, const GridSpec& g, const Eigen::Vector3i& at);

/// eq 20: repulsive radius for speed V between R_min (at the band's low end) and R_max.
struct RadiusLaw {
  double speed_low_mps{60}, speed_high_mps{140};
  double r_min_leader_m{25}, r_min_follower_m{20};
  double r_max_leader_cap_m{50}, r_max_follower_cap_m{40};
};
[[nodiscard]] double RepulsiveRadius(const RadiusLaw& law, double r_min_m, double r_max_m,
                                     double speed_mps);
/// Law variant (docs/MODEL.md, "Law variants"): the repulsive radius of a moving obstacle
/// from time to contact, max(r_static, r_body + v_c t_c) with v_c = max(0, -(dp . dv) / |dp|)
/// the closing speed (dp, dv: the obstacle's position and velocity relative to the
/// follower; horizontal only when `planar`). r_static when t_contact_s is 0 (off).
[[nodiscard]] double ClosingSpeedRadius(double r_static_m, double r_body_m, const Vec3& dp_m,
                                        const Vec3& dv_mps, double t_contact_s, bool planar);

/// eq 21: R_max from the shape's minfiguredist, for the leader or a follower.
[[nodiscard]] double RMax(const RadiusLaw& law, bool leader, double min_figure_dist_m);

/// eq 23 velocity-command gains and caps (forward, lateral, vertical).
struct VelocityCommandGains {
  Vec3 gain{0.15, 0.20, 0.15};
  Vec3 cap_mps{5.0, 6.0, 3.0};
  /// Law variant (off at 1, the paper's law): the caps are multiplied by this while the
  /// follower is inside any repulsor's radius (its potential non-zero), so that avoidance is
  /// not held to the formation-keeping caps (docs/MODEL.md, "Law variants").
  double avoidance_cap_scale{1.0};
  /// ... while any repulsion acts (true), or only an obstacle's or a no-fly zone's (false).
  bool avoidance_cap_aircraft{true};
};

enum class GradientSolver { kStencil, kFullGrid, kAnalytic };

/// The APF answer for one follower at one APF tick.
struct ApfCommand {
  Vec3 force_leader{Vec3::Zero()};        ///< F = -grad U, leader frame
  Vec3 direction_follower{Vec3::Zero()};  ///< unit descent direction d, follower frame (eq 22)
  double forward_mps{0}, lateral_mps{0}, up_mps{0};  ///< eq 23 (+ h_Vclear in 3D)
  Eigen::Vector3i grid_index{0, 0, 0};
};

/// True when the follower at NED point x is inside any repulsor's radius (a no-fly zone's only
/// within its altitude band): a repulsive potential acts on it. Without `aircraft`, only
/// obstacles and no-fly zones count.
[[nodiscard]] bool AnyRepulsionActive(const Field& f, const Vec3& x_ned_m, bool aircraft = true);

/// The follower frame is its heading frame (forward, right, down) as in eq 24.
[[nodiscard]] ApfCommand SolveApf(const Field& f, const GridSpec& g, GradientSolver solver,
                                  const VelocityCommandGains& v, const Vec3& follower_pos_ned_m,
                                  double follower_heading_rad);

/// Leader-frame rotation: heading only (2D, or `attitude = false`), or heading, pitch and
/// roll (3-2-1, body to NED).
[[nodiscard]] Eigen::Matrix3d LeaderRotation(double psi_rad, double theta_rad, double phi_rad,
                                             bool attitude);
/// LeaderRotation written into `*r`, entry by entry (the simulator's every step: a matrix
/// returned and copied is read back right after its entries were stored, which stalls
/// store-to-load forwarding).
void SetLeaderRotation(double psi_rad, double theta_rad, double phi_rad, bool attitude,
                       Eigen::Matrix3d* r);
/// The angles' sines and cosines that SetLeaderRotationFrom takes: `sc` = {sin psi, cos psi,
/// sin theta, cos theta, sin phi, cos phi} (the last four only with `attitude`).
void LeaderFrameSinCos(double psi_rad, double theta_rad, double phi_rad, bool attitude, double* sc);
/// SetLeaderRotation from LeaderFrameSinCos's `sc`.
void SetLeaderRotationFrom(const double* sc, bool attitude, Eigen::Matrix3d* r);

}  // namespace wingman
