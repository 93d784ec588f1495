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

#include "aircraft_stage.h"
#include "step_laws.h"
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

/// The world metrics' pre-filter for eight runs flown side by side with the same aircraft
/// count, pairs and zones, aircraft-major (block i of the aircraft stage holds aircraft i of
/// run l in lane l): after each advance, from the blocks' positions, which of each run's pair
/// separations and no-fly clearances could change a metric or an event at the next step. A
/// check is "far", and skipped, when its squared distance exceeds its threshold (the run's
/// Beyond2 for it, which the run writes into Threshold as it changes) by a relative 1e-12,
/// so that the run's own test, d2 > threshold, surely skips it too, rounding included; NaN
/// is never far. Checks are numbered pairs first, then zone z's clearance of aircraft i at
/// pairs + z * aircraft + i; at most 64 (Fits).
class NearStage {
 public:
  static constexpr int kRuns = 8;  ///< lane::kMaxLanes
  [[nodiscard]] static bool Fits(int aircraft, int pairs, int zones) {
    const int checks = pairs + zones * aircraft;
    return checks > 0 && checks <= kMaxChecks;
  }
  /// `pairs`: aircraft indices (a, b) of every run's pairs, in its order.
  void Bind(int aircraft, std::span<const std::pair<int, int>> pairs, int zones);
  /// Check k's threshold of run l: Threshold(l)[k * kRuns].
  [[nodiscard]] double* Threshold(int l) { return &threshold_[0].v[l]; }
  /// Zone z's centre (north, east) of run l.
  void SetZoneCentre(int l, int z, double north_m, double east_m);
  /// The near checks of every run, from the stage's positions now (on the stage's path).
  void Run(const AircraftStage& stage);
  /// Run l's near checks: bit k of *Near(l) is set when check k is near.
  [[nodiscard]] const std::uint64_t* Near(int l) const { return &near_[l]; }

 private:
  static constexpr int kMaxChecks = 64;
  struct alignas(64) Row {
    double v[kRuns];
  };
  static_assert(sizeof(Row) == kRuns * sizeof(double));  // Threshold's stride
  int aircraft_ = 0, zones_ = 0;
  std::vector<int> pair_a_, pair_b_;
  std::vector<Row> threshold_;  // [check][run]
  std::vector<Row> centre_;     // [2 z + axis][run]
  std::uint64_t near_[kRuns] = {};
};

/// RandomStream::Normals' transcendental part on `path`'s lanes (the same bits as
/// RandomStream::BoxMullerScalar). Throws std::invalid_argument when this CPU cannot run `path`.
RandomStream::BoxMuller BoxMullerOf(SimdPath path);

}  // namespace wingman
