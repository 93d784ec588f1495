#pragma once
/// Counter-based random streams (Random123's Philox4x64-10). Every number of run `run` of a
/// campaign with seed `seed` on stream `stream` is a pure function of (seed, run, stream, n):
/// the same whatever the thread count, order, shard or resume.

#include <Random123/philox.h>

#include <cmath>
#include <cstdint>

#include "wingman/math.h"

namespace wingman {

/// Stored with every campaign so that a result names the generator that made it.
inline constexpr const char* kRandomAlgorithm =
    "Random123 1.14 Philox4x64-10; key (seed, run); counter (stream, block, 0, 0); "
    "uniform = top 53 bits * 2^-53; normal = Box-Muller";

/// Stream numbers. Dispersion d uses kDispersionBase + d.
enum StreamId : std::uint64_t {
  kStreamGenerators = 1,
  kStreamLatinHypercube = 2,
  kStreamPositionNoise = 3,
  kStreamWind = 4,
  kStreamDropout = 5,
  kStreamDispersionBase = 1000,
};

/// One stream: four 64-bit words per Philox call, consumed in order.
class RandomStream {
 public:
  RandomStream(std::uint64_t seed, std::uint64_t run, std::uint64_t stream)
      : key_{{seed, run}}, ctr_{{stream, 0, 0, 0}} {}

  std::uint64_t Bits() {
    if (used_ == 4) {
      block_ = philox_(ctr_, key_);
      ++ctr_.v[1];
      used_ = 0;
    }
    return block_.v[used_++];
  }
  /// Uniform in [0, 1).
  double Uniform() { return static_cast<double>(Bits() >> 11) * 0x1.0p-53; }
  /// Uniform in (0, 1).
  double UniformOpen() { return (static_cast<double>(Bits() >> 11) + 0.5) * 0x1.0p-53; }
  /// Standard normal (Box-Muller; the second value of each pair is kept for the next call).
  double Normal() {
    if (has_spare_) {
      has_spare_ = false;
      return spare_;
    }
    const double r = std::sqrt(-2.0 * math::Log(UniformOpen()));
    const double a = 2.0 * 3.14159265358979323846 * Uniform();
    spare_ = r * math::Sin(a);
    has_spare_ = true;
    return r * math::Cos(a);
  }

 private:
  r123::Philox4x64 philox_;
  r123::Philox4x64::key_type key_;
  r123::Philox4x64::ctr_type ctr_;
  r123::Philox4x64::ctr_type block_{};
  int used_{4};
  double spare_{0};
  bool has_spare_{false};
};

}  // namespace wingman
