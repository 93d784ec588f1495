#pragma once
/// Private to wingman_core: the APF formation control of the guidance stage in SIMD lanes
/// (docs/ARCHITECTURE.md, "The step in lanes"): UpdateApfControl for a run's followers side by
/// side, with the bits of one call each (the law is written once, laws::ApfControl).

#include <memory>
#include <span>

#include "step_laws.h"
#include "wingman/formation.h"
#include "wingman/leader.h"
#include "wingman/sim.h"
#include "wingman/simd.h"

namespace wingman {

/// One follower: UpdateApfControl's arguments and results, by pointer.
struct ApfControlLane {
  const ApfCommand* command{nullptr};
  const Kinematics* follower{nullptr};  ///< position, ground velocity, heading at t
  double slot_height_m{0};
  ApfControlMemory* memory{nullptr};   ///< advanced
  AutopilotTargets* targets{nullptr};  ///< written
  double* bank_offset_rad{nullptr};    ///< written
  const LeaderData* leader{nullptr};   ///< the leader's data at t, of this follower's run
};

/// UpdateApfControl(g, *memory, *command, leader, follower..., slot_height_m, planar, dt_s) for
/// every lane, W at a time on the path it was built for. Holds its lane blocks from call to
/// call (one per run; not shared between threads).
class ApfControlStage {
 public:
  /// Throws std::invalid_argument when this CPU cannot run `path`.
  explicit ApfControlStage(SimdPath path);
  ~ApfControlStage();
  void Step(const ApfControlGains& g, bool planar, double dt_s,
            std::span<const ApfControlLane> lanes);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// The pilot's inputs after its scalar part (LeaderHeadingTarget is laws::PilotHeading of
/// them); advances `memory` (the route's leg).
laws::PilotInput<double> PilotInputOf(const LeaderGuidance& g, const Vec2& start_ne_m,
                                      double bank_rad, const Vec2& wind_ne_mps, const LeaderView& v,
                                      LeaderPilotMemory* memory);

/// One guided leader: the pilot's inputs at t, and where its heading target goes.
struct PilotLane {
  laws::PilotInput<double> in;
  double* heading_rad{nullptr};  ///< written
};

/// laws::PilotHeading for the leaders of runs flown side by side (the same bits as
/// LeaderHeadingTarget for each), W at a time on the path it was built for.
class PilotStage {
 public:
  /// Throws std::invalid_argument when this CPU cannot run `path`.
  explicit PilotStage(SimdPath path);
  ~PilotStage();
  void Step(std::span<const PilotLane> lanes);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace wingman
