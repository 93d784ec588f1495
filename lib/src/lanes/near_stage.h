#pragma once
/// Private to wingman_core: the world metrics' stage in SIMD lanes (docs/ARCHITECTURE.md, "The
/// step in lanes"), implemented beside the aircraft stage (aircraft_step.cpp), whose kernels
/// it shares.

#include <cstdint>
#include <span>
#include <utility>
#include <vector>

#include "lanes/aircraft_stage.h"

namespace wingman {

/// The world metrics of eight runs flown side by side with the same aircraft count, pairs and
/// zones, aircraft-major (block i of the aircraft stage holds aircraft i of run l in lane l):
/// at each step, from the blocks' positions at t before the advance, every run's pair
/// separations and no-fly clearances with the laws of its own WorldMetrics (laws::PairCheck,
/// ZoneCheck, LeastOf), W runs at a time. While a run is bound here the checks' state is
/// here, not in the run: each check's threshold, least, when and time inside, and each zone's
/// least over the followers (the run puts them in at BindNear and takes them back at
/// SyncNear). What is left to the run is what a check must look at (its events): Look(l).
/// Checks are numbered pairs first, then zone z's clearance of aircraft i at
/// pairs + z * aircraft + i; at most 64 (Fits). Check k's entries of run l are at
/// [k * kRuns] from the pointers below, zone z's at [j * kRuns] from Zone(l, z) (north, east,
/// radius, floor, ceiling) and ZoneLeast(l, z) (least, who, when).
class NearStage {
 public:
  static constexpr int kRuns = 8;  ///< lane::kMaxLanes
  [[nodiscard]] static bool Fits(int aircraft, int pairs, int zones) {
    const int checks = pairs + zones * aircraft;
    return checks > 0 && checks <= kMaxChecks;
  }
  /// `pairs`: aircraft indices (a, b) of every run's pairs, in its order.
  void Bind(int aircraft, std::span<const std::pair<int, int>> pairs, int zones);
  [[nodiscard]] double* UnchangedBeyondSq(int l) { return &unchanged_sq_[0].v[l]; }
  [[nodiscard]] double* Least(int l) { return &least_[0].v[l]; }
  [[nodiscard]] double* When(int l) { return &when_[0].v[l]; }
  [[nodiscard]] double* Inside(int l) { return &inside_[0].v[l]; }
  [[nodiscard]] double* Sep(int l) { return &sep_.v[l]; }
  [[nodiscard]] double* Zone(int l, int z) { return &zone_[5 * z].v[l]; }
  [[nodiscard]] double* ZoneLeast(int l, int z) { return &zone_least_[3 * z].v[l]; }
  /// Every run's checks at t, from the stage's positions now (on the stage's path).
  void Run(const AircraftStage& stage, double t, double dt, bool interval);
  /// Run l's checks to look at after Run: bit k of *Look(l) for check k.
  [[nodiscard]] const std::uint64_t* Look(int l) const { return &look_[l]; }

 private:
  static constexpr int kMaxChecks = 64;
  struct alignas(64) Row {
    double v[kRuns];
  };
  static_assert(sizeof(Row) == kRuns * sizeof(double));  // the entries' stride
  int aircraft_ = 0, zones_ = 0;
  std::vector<int> pair_a_, pair_b_;
  std::vector<Row> unchanged_sq_, least_, when_, inside_;  // [check][run]
  std::vector<Row> zone_, zone_least_;                     // [5 z + j][run], [3 z + j][run]
  Row sep_{};
  std::uint64_t look_[kRuns] = {};
};

}  // namespace wingman
