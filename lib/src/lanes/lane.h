#pragma once
/// Private to wingman_core: the lane types the per-aircraft step is written over
/// (docs/ARCHITECTURE.md, "The step in lanes"). A lane type is `double` (one lane, the scalar
/// path) or an xsimd batch of doubles (2 with SSE2, 4 with AVX2, 8 with AVX-512). The step
/// uses only the operations below, so that every lane executes exactly the IEEE operations
/// of the scalar path, in its order, and a run's bits depend neither on the lane width nor on
/// its neighbours:
///   + - * / and Neg, never unary minus (never a contracted FMA: -ffp-contract=off; FMA only
///   inside SLEEF's deterministic FMA functions, `finz`, the same on every path),
///   <, >, <=, == (ordered compares; `!=` is written Not(a == b), because SSE2's cmpneq and
///   AVX-512's NEQ_OQ disagree on NaN), Select for every branch (Any to skip a law no lane needs),
///   Abs, Sqrt (IEEE-exact), and SinCos, Sin, Cos, Atan, Asin, Hypot and Log from SLEEF, which
///   return the same bits at every width.

#include <cmath>
#include <numbers>

#include "wingman/math.h"

#if defined(WINGMAN_LANE_SIMD)
#include <xsimd/xsimd.hpp>
#endif

namespace wingman::lane {

#define WINGMAN_LANE [[gnu::always_inline]] inline

// ---- one lane: double ---------------------------------------------------------------------
template <class V>
struct Traits;
template <>
struct Traits<double> {
  using Mask = bool;
  static constexpr int kWidth = 1;
};

WINGMAN_LANE double Select(bool c, double a, double b) { return c ? a : b; }
WINGMAN_LANE bool Any(bool m) { return m; }
WINGMAN_LANE bool All(bool m) { return m; }
WINGMAN_LANE unsigned Bits(bool m) { return m ? 1u : 0u; }  ///< lane l's mask at bit l
WINGMAN_LANE double Abs(double x) { return std::fabs(x); }
WINGMAN_LANE bool Not(bool m) { return !m; }
WINGMAN_LANE double Neg(double x) { return -x; }
WINGMAN_LANE void SinCos(double x, double* s, double* c) { math::SinCos(x, s, c); }
WINGMAN_LANE double Sin(double x) { return math::Sin(x); }
WINGMAN_LANE double Cos(double x) { return math::Cos(x); }
WINGMAN_LANE double Atan(double x) { return math::Atan(x); }
WINGMAN_LANE double Asin(double x) { return math::Asin(x); }
WINGMAN_LANE double WrapPi(double a) { return math::WrapPi(a); }
WINGMAN_LANE double Hypot(double x, double y) { return math::Hypot(x, y); }
WINGMAN_LANE double Log(double x) { return math::Log(x); }
WINGMAN_LANE double Sqrt(double x) { return std::sqrt(x); }

#if defined(WINGMAN_LANE_SIMD)
// ---- W lanes: xsimd batches (each SIMD translation unit is built for its own target) --------
template <class A>
struct Traits<xsimd::batch<double, A>> {
  using Mask = xsimd::batch_bool<double, A>;
  static constexpr int kWidth = static_cast<int>(xsimd::batch<double, A>::size);
};

template <class A>
WINGMAN_LANE xsimd::batch<double, A> Select(const xsimd::batch_bool<double, A>& c,
                                            const xsimd::batch<double, A>& a,
                                            const xsimd::batch<double, A>& b) {
  return xsimd::select(c, a, b);
}
template <class A>
WINGMAN_LANE bool Any(const xsimd::batch_bool<double, A>& m) {
  return xsimd::any(m);
}
template <class A>
WINGMAN_LANE bool All(const xsimd::batch_bool<double, A>& m) {
  return xsimd::all(m);
}
template <class A>
WINGMAN_LANE xsimd::batch<double, A> Abs(const xsimd::batch<double, A>& x) {
  return xsimd::abs(x);
}
template <class A>
WINGMAN_LANE xsimd::batch_bool<double, A> Not(const xsimd::batch_bool<double, A>& m) {
  return ~m;
}
/// The sign bit flipped, as scalar negation does. (xsimd's AVX-512 negation computes 0 - x,
/// which gives +0 for +0 where the scalar path gives -0: Lanes.EveryPathStepsTheScalarPathsBits
/// caught it.)
template <class A>
WINGMAN_LANE xsimd::batch<double, A> Neg(const xsimd::batch<double, A>& x) {
  return x ^ xsimd::batch<double, A>(-0.0);
}

// SLEEF's deterministic FMA functions at the path's width N (EXT: its extension), the same for
// every path but the names.
#define WINGMAN_SLEEF_LANES(N, EXT)                                                     \
  WINGMAN_LANE void SinCos(const Batch& x, Batch* s, Batch* c) {                        \
    const auto r = Sleef_finz_sincosd##N##_u35##EXT(x);                                 \
    *s = r.x;                                                                           \
    *c = r.y;                                                                           \
  }                                                                                     \
  WINGMAN_LANE Batch Hypot(const Batch& x, const Batch& y) {                            \
    return Sleef_finz_hypotd##N##_u35##EXT(x, y);                                       \
  }                                                                                     \
  WINGMAN_LANE Batch Sin(const Batch& x) { return Sleef_finz_sind##N##_u35##EXT(x); }   \
  WINGMAN_LANE Batch Cos(const Batch& x) { return Sleef_finz_cosd##N##_u35##EXT(x); }   \
  WINGMAN_LANE Batch Atan(const Batch& x) { return Sleef_finz_atand##N##_u35##EXT(x); } \
  WINGMAN_LANE Batch Asin(const Batch& x) { return Sleef_finz_asind##N##_u35##EXT(x); } \
  WINGMAN_LANE Batch Log(const Batch& x) { return Sleef_finz_logd##N##_u10##EXT(x); }

#if defined(__AVX512F__)
using Batch = xsimd::batch<double, xsimd::avx512f>;
WINGMAN_SLEEF_LANES(8, avx512f)
/// IEEE-exact, as std::sqrt (masked with every lane on: GCC 12 warns about the unmasked form's
/// undefined source operand).
WINGMAN_LANE Batch Sqrt(const Batch& x) { return _mm512_mask_sqrt_pd(x, 0xFF, x); }
WINGMAN_LANE unsigned Bits(const xsimd::batch_bool<double, xsimd::avx512f>& m) {
  return static_cast<__mmask8>(m);
}
#elif defined(__AVX2__)
using Batch = xsimd::batch<double, xsimd::avx2>;
WINGMAN_SLEEF_LANES(4, avx2)
WINGMAN_LANE Batch Sqrt(const Batch& x) { return xsimd::sqrt(x); }  // IEEE-exact
WINGMAN_LANE unsigned Bits(const xsimd::batch_bool<double, xsimd::avx2>& m) {
  return static_cast<unsigned>(_mm256_movemask_pd(m));
}
#else
using Batch = xsimd::batch<double, xsimd::sse2>;
WINGMAN_SLEEF_LANES(2, avx2128)  // SLEEF's 128-bit FMA functions (AVX2), as math.h's
WINGMAN_LANE Batch Sqrt(const Batch& x) { return xsimd::sqrt(x); }  // IEEE-exact
WINGMAN_LANE unsigned Bits(const xsimd::batch_bool<double, xsimd::sse2>& m) {
  return static_cast<unsigned>(_mm_movemask_pd(m));
}
#endif
/// WrapPi in every lane: math::WrapPi's two first cases (the angle itself in (-pi, pi), one turn
/// off a -+ 2 pi) in the lanes, when every lane is in one of them; else the scalar function
/// lane by lane.
WINGMAN_LANE Batch WrapPi(const Batch& a) {
  const Batch pi(std::numbers::pi), two_pi(2.0 * std::numbers::pi), turn(math::kOneTurn);
  const auto above = a > pi && a < turn;
  const auto below = a < Neg(pi) && a > Neg(turn) && Not(a == Neg(two_pi));
  if (xsimd::all(xsimd::abs(a) < pi || above || below)) {
    return xsimd::select(above, a - two_pi, xsimd::select(below, a + two_pi, a));
  }
  alignas(64) double x[Batch::size];
  a.store_aligned(x);
  for (double& v : x) v = math::WrapPi(v);
  return Batch::load_aligned(x);
}
#undef WINGMAN_SLEEF_LANES
#endif  // WINGMAN_LANE_SIMD

template <class V>
using Mask = typename Traits<V>::Mask;

/// v < lo ? lo : (v > hi ? hi : v), the scalar Clamp (types.h) in every lane.
template <class V>
WINGMAN_LANE V Clamp(const V& v, const V& lo, const V& hi) {
  return Select(v < lo, lo, Select(v > hi, hi, v));
}
/// x finite (not NaN, not infinite): x - x is 0 exactly then, NaN otherwise.
template <class V>
WINGMAN_LANE Mask<V> Finite(const V& x) {
  return (x - x) == V(0.0);
}

#undef WINGMAN_LANE

}  // namespace wingman::lane
