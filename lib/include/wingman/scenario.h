#pragma once
/// A concrete scenario: the plant and its control design, the aircraft and their initial
/// states, the leader's manoeuvre schedule and the formation shape schedule. Immutable.

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "wingman/airframe.h"
#include "wingman/apf.h"
#include "wingman/avoidance.h"
#include "wingman/control.h"
#include "wingman/formation.h"
#include "wingman/world.h"

namespace wingman {

enum class FollowerMode { kAutonomous, kFormation };

/// Which formation law the followers in formation mode fly.
enum class FormationLaw { kPid, kApf };

/// Everything the APF guidance needs (Sects. VI-VIII). Defaults in docs/GUIDANCE.md.
struct ApfSpec {
  bool planar{true};  ///< 2D (Sect. VII) or 3D (Sect. VIII)
  GradientSolver solver{GradientSolver::kStencil};
  double rate_hz{1.0};
  bool body_frame{true};  ///< 3D: grid rotated with the leader's pitch and roll too
  double k_a{1.0};
  RepulsionLaw law{RepulsionLaw::kDang};
  RepulsionGains leader{2.0e4, 10.0}, follower{2.0e4, 10.0}, obstacle{2.0e4, 10.0},
      no_fly{5.0e5, 500.0};
  double firas_min_distance_m{0.1};
  RadiusLaw radius;
  GridSpec grid;
  VelocityCommandGains velocity;  ///< its avoidance_cap_scale is a law variant (1: off)
  ApfControlGains control;
  // Law variants, each off by default (the paper's law); docs/MODEL.md, "Law variants".
  /// Fraction of the shared data's age by which every state is dead-reckoned (at its own
  /// velocity) before the field is built: 0 off, 1 the whole age.
  double latency_compensation{0};
  /// ... along a coordinated turn at each aircraft's bank rather than straight.
  bool latency_compensation_turn{false};
  /// At a shape change, followers take the new slots that minimise the sum of squared
  /// distances (leader frame) instead of slot k for follower k.
  bool slot_assignment{false};
  /// Moving obstacles' repulsive radius from time to contact (ClosingSpeedRadius): 0 off.
  double time_to_contact_s{0};
  /// Predictive avoidance (AvoidPredicted, `apf.predictive_avoidance`): off at horizon_s 0.
  PredictiveAvoidanceSpec predictive;
};

/// Initial state of one aircraft: NED position, heading, and speed (absolute).
struct AircraftInit {
  Vec3 pos_ned_m{Vec3::Zero()};
  double heading_rad{0};
  std::optional<double> speed_mps;  ///< trim speed when absent
};

/// One time-tagged entry of the schedule (or of the run-time command stream). Any subset of
/// manoeuvre, shape change, follower-mode change and an obstacle dropped into the world.
struct ScheduleEntry {
  double time_s{0};
  std::optional<ManoeuvreCommand> manoeuvre;
  std::optional<FormationShape> shape;
  std::optional<FollowerMode> follower_mode;
  std::optional<Obstacle> obstacle;  ///< joins the world from this entry's step on
  std::string origin;                ///< "file:line" the entry came from, for messages
};

/// Tolerances of the formation metrics.
struct MetricsOptions {
  double formation_tolerance_m{10.0};  ///< a follower is "in slot" within this distance
  double formation_hold_s{5.0};        ///< ... and a formation is reached once all stay for this
  double collision_distance_m{5.0};
  double separation_distance_m{15.0};  ///< a pair closer than this is a separation event
};

/// How the manned leader's pilot steers (docs/MODEL.md, "The leader's pilot").
enum class LeaderGuidanceMode {
  kHeading,  ///< today's heading hold: scheduled headings are headings
  kTrack,    ///< scheduled headings are ground tracks, held with a wind correction angle
  kRoute,    ///< waypoints flown as legs (course hold, cross-track capture, turn anticipation)
};

/// The leader's flight director. The pilot knows the mean wind (`disturbances.
/// wind_mean_ned_mps`, as a forecast or the FMS gives it), not the gusts.
struct LeaderGuidance {
  LeaderGuidanceMode mode{LeaderGuidanceMode::kHeading};
  std::vector<Vec2> waypoints_ne_m;  ///< route: the legs start at the leader's initial position
  double bank_rad{0};     ///< track/route: the bank of the pilot's turns (0: the autopilot's)
  double turn_lead_s{0};  ///< route: each turn starts this much earlier (negative: later)
  double capture_distance_m{1500};  ///< route: cross-track error turned into an intercept angle
  double max_intercept_rad{Deg(30)};
};

/// Simulation stops with a status when any aircraft leaves this envelope.
struct EnvelopeLimits {
  double speed_deviation_mps{40.0};
  double alpha_deviation_rad{Deg(15)};
  double bank_rad{Deg(75)};
  double pitch_deviation_rad{Deg(30)};
};

/// Per-run disturbances (all off by default; a campaign turns them on). Drawn from the run's
/// own random streams, keyed by (random_seed, random_run).
struct Disturbances {
  double position_noise_m{0};     ///< s.d. per axis of the positions shared at each APF tick
  double latency_s{0};            ///< age of the shared data the fields are built from
  double dropout_probability{0};  ///< per follower and APF tick: no new command (hold last)
  Vec3 wind_mean_ned_mps{Vec3::Zero()};
  double turbulence_sd_mps{0};    ///< first-order Gauss-Markov gusts per axis and aircraft
  double turbulence_time_s{5};    ///< their correlation time
  double turbulence_rate_hz{10};  ///< how often they are drawn
};

/// A follower in formation is "stalled in a local minimum" when for `time_s` it stays more
/// than `distance_factor` formation tolerances from its slot while the exact APF force at its
/// position is below `force_ratio` of the bare attraction K_a e (attraction cancelled by
/// repulsion). The window is long because a follower held off by a no-fly zone it is flying
/// past is in the same balance, for a while.
struct StallDetection {
  bool enabled{true};
  double time_s{60};
  double distance_factor{3};
  double force_ratio{0.25};
};

struct ScenarioSpec {
  std::string name{"scenario"};
  double duration_s{60.0};
  double dt_s{0.01};
  AirframeParams airframe{DefaultAirframe()};
  InnerLoopWeights weights;
  AutopilotGains autopilot;
  FormationPidGains formation_pid;
  FormationLaw law{FormationLaw::kPid};
  ApfSpec apf;
  World world;
  int followers{4};
  double spacing_m{50.0};
  FormationShape initial_shape;
  AircraftInit leader;
  LeaderGuidance leader_guidance;
  std::vector<AircraftInit> follower_init;  ///< one per follower
  FollowerMode follower_mode{FollowerMode::kFormation};
  std::vector<ScheduleEntry> schedule;  ///< sorted by time (stable)
  MetricsOptions metrics;
  EnvelopeLimits envelope;
  Disturbances disturbances;
  StallDetection stall;
  std::uint64_t random_seed{0};  ///< key of the disturbance streams (a campaign's seed ...)
  std::uint64_t random_run{0};   ///< ... and run id)
};

}  // namespace wingman
