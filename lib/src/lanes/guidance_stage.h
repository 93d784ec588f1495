#pragma once
/// Private to wingman_core: the leader's pilot of the guidance stage in SIMD lanes
/// (docs/ARCHITECTURE.md, "The step in lanes"): LeaderHeadingTarget for the leaders of runs
/// flown side by side, with the bits of one call each (the law is written once,
/// laws::PilotHeading). The APF followers' formation control runs in the aircraft stage
/// (AircraftLane::formation).

#include <cstdint>
#include <memory>
#include <span>
#include <utility>
#include <vector>

#include "lanes/aircraft_stage.h"
#include "lanes/step_laws.h"
#include "wingman/formation.h"
#include "wingman/leader.h"
#include "wingman/random.h"
#include "wingman/sim.h"
#include "wingman/simd.h"

namespace wingman {

/// The pilot's inputs after its scalar part into `*in` (LeaderHeadingTarget is
/// laws::PilotHeading of them); advances `memory` (the route's leg).
void PilotInputOf(const LeaderGuidance& g, const Vec2& start_ne_m, double bank_rad,
                  const Vec2& wind_ne_mps, const LeaderView& v, LeaderPilotMemory* memory,
                  laws::PilotInput<double>* in);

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

/// RandomStream::Normals' transcendental part on `path`'s lanes (the same bits as
/// RandomStream::BoxMullerScalar). Throws std::invalid_argument when this CPU cannot run `path`.
RandomStream::BoxMuller BoxMullerOf(SimdPath path);

}  // namespace wingman
