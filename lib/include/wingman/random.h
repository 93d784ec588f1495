#pragma once
/// Counter-based random streams (Random123's Philox4x64-10). Every number of run `run` of a
/// campaign with seed `seed` on stream `stream` is a pure function of (seed, run, stream, n):
/// the same whatever the thread count, order, shard or resume.

#include <Random123/philox.h>

#include <algorithm>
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
    const double u_open = UniformOpen();  // the radius's uniform, then the angle's
    const double u = Uniform();
    double r_cos;
    BoxMullerScalar(&u_open, &u, &r_cos, &spare_, 1);
    has_spare_ = true;
    return r_cos;
  }

  /// Box-Muller's transcendental part for `pairs` (at most kPairsPerCall) pairs of uniforms:
  /// r = sqrt(-2 log(u_open[k])), a = 2 pi u[k], r_cos[k] = r cos(a), r_sin[k] = r sin(a),
  /// with Normal()'s operations (SIMD lanes: BoxMullerOf in the library).
  using BoxMuller = void (*)(const double* u_open, const double* u, double* r_cos, double* r_sin,
                             int pairs);
  static constexpr int kPairsPerCall = 8;
  /// Box-Muller's arithmetic, one pair at a time (Normal()'s).
  static void BoxMullerScalar(const double* u_open, const double* u, double* r_cos, double* r_sin,
                              int pairs) {
    for (int k = 0; k < pairs; ++k) {
      const double r = std::sqrt(-2.0 * math::Log(u_open[k]));
      const double a = 2.0 * 3.14159265358979323846 * u[k];
      double sn, cs;
      math::SinCos(a, &sn, &cs);
      r_cos[k] = r * cs;
      r_sin[k] = r * sn;
    }
  }
  /// `count` standard normals into `out`: the bits of `count` calls of Normal() (the stream
  /// left where they leave it), their pairs' transcendental part `box_muller`'s, up to
  /// kPairsPerCall at a time.
  void Normals(double* out, int count, BoxMuller box_muller = BoxMullerScalar) {
    int k = 0;
    if (has_spare_ && count > 0) {
      has_spare_ = false;
      out[k++] = spare_;
    }
    while (k < count) {
      const int pairs = std::min((count - k + 1) / 2, kPairsPerCall);
      double u_open[kPairsPerCall], u[kPairsPerCall], c[kPairsPerCall], s[kPairsPerCall];
      for (int j = 0; j < pairs; ++j) {
        u_open[j] = UniformOpen();  // Normal()'s order: the radius's uniform, then the angle's
        u[j] = Uniform();
      }
      box_muller(u_open, u, c, s, pairs);
      for (int j = 0; j < pairs; ++j) {
        out[k++] = c[j];
        if (k < count) {
          out[k++] = s[j];
        } else {
          spare_ = s[j];
          has_spare_ = true;
        }
      }
    }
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
