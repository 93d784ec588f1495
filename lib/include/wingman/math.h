#pragma once
/// The transcendental functions every result of wingman goes through (docs/MODEL.md,
/// "Arithmetic"): SLEEF's deterministic FMA functions (`finz`), which return the same bits in
/// scalar code and in every vector extension (128-bit AVX2, AVX2, AVX-512), on any x86-64 with
/// FMA and AVX2 and any glibc, since they use FMA in a fixed order and no libm. (The no-FMA
/// `cinz` set runs on any x86-64 too, at about 1.35 times their cost; wingman refuses a CPU
/// without FMA and AVX2 instead: ArithmeticSupported, wingman/simd.h.) glibc's own functions
/// are not guaranteed to round alike across versions, so a run's bits would otherwise depend
/// on the machine's libm. Square roots, divisions and the basic operations are IEEE-exact and
/// stay as they are (never contracted into an FMA). Accuracy: 3.5 ULP for the trigonometric
/// functions and hypot (u35, the hot path's: the 1-ULP versions cost twice as much, and
/// hypot's 0.5-ULP version seven times), 1.0 ULP for exp, log and pow (u10), 1.5 ULP for erfc.
/// The aircraft stage's lanes (lib/src/lane.h) call the same functions at their width.

#include <emmintrin.h>  // __m128d (the functions below are VEX-encoded: AVX2 with FMA)
#include <sleef.h>

#include <cmath>
#include <numbers>

namespace wingman::math {

/// One double through SLEEF's 128-bit AVX2 function (lane 0 of 2): the same bits as its scalar
/// (`purecfma`) and wider versions.
#define WINGMAN_SLEEF1(call) _mm_cvtsd_f64(call)

[[nodiscard]] inline double Sin(double x) {
  return WINGMAN_SLEEF1(Sleef_finz_sind2_u35avx2128(_mm_set_sd(x)));
}
[[nodiscard]] inline double Cos(double x) {
  return WINGMAN_SLEEF1(Sleef_finz_cosd2_u35avx2128(_mm_set_sd(x)));
}
/// sin and cos of one angle (not always the bits of Sin and Cos: each its own rounding).
inline void SinCos(double x, double* s, double* c) {
  const Sleef___m128d_2 r = Sleef_finz_sincosd2_u35avx2128(_mm_set_sd(x));
  *s = _mm_cvtsd_f64(r.x);
  *c = _mm_cvtsd_f64(r.y);
}
[[nodiscard]] inline double Tan(double x) {
  return WINGMAN_SLEEF1(Sleef_finz_tand2_u35avx2128(_mm_set_sd(x)));
}
[[nodiscard]] inline double Asin(double x) {
  return WINGMAN_SLEEF1(Sleef_finz_asind2_u35avx2128(_mm_set_sd(x)));
}
[[nodiscard]] inline double Atan(double x) {
  return WINGMAN_SLEEF1(Sleef_finz_atand2_u35avx2128(_mm_set_sd(x)));
}
[[nodiscard]] inline double Atan2(double y, double x) {
  return WINGMAN_SLEEF1(Sleef_finz_atan2d2_u35avx2128(_mm_set_sd(y), _mm_set_sd(x)));
}
[[nodiscard]] inline double Exp(double x) {
  return WINGMAN_SLEEF1(Sleef_finz_expd2_u10avx2128(_mm_set_sd(x)));
}
[[nodiscard]] inline double Log(double x) {
  return WINGMAN_SLEEF1(Sleef_finz_logd2_u10avx2128(_mm_set_sd(x)));
}
[[nodiscard]] inline double Log10(double x) {
  return WINGMAN_SLEEF1(Sleef_finz_log10d2_u10avx2128(_mm_set_sd(x)));
}
[[nodiscard]] inline double Pow(double x, double y) {
  return WINGMAN_SLEEF1(Sleef_finz_powd2_u10avx2128(_mm_set_sd(x), _mm_set_sd(y)));
}
[[nodiscard]] inline double Hypot(double x, double y) {
  return WINGMAN_SLEEF1(Sleef_finz_hypotd2_u35avx2128(_mm_set_sd(x), _mm_set_sd(y)));
}
[[nodiscard]] inline double Erfc(double x) {
  return WINGMAN_SLEEF1(Sleef_finz_erfcd2_u15avx2128(_mm_set_sd(x)));
}

#undef WINGMAN_SLEEF1

/// WrapPi's one-turn case holds for pi < |a| < kOneTurn: the quotient of remainder(a, 2 pi) is
/// then 1 (pi is exactly half of 2 pi, and 9 is below 3 pi).
inline constexpr double kOneTurn = 9.0;

/// Wraps an angle to (-pi, pi] (exact: remainder is). Inlined everywhere, so that the SIMD
/// kernels, which call it for their out-of-range lanes, emit no copy of their own.
[[nodiscard, gnu::always_inline]] inline double WrapPi(double a_rad) {
  constexpr double kPi = std::numbers::pi;
  // remainder(a, 2 pi) is a itself for |a| <= pi: the common case skips libm's slow remainder
  // (same bits: remainder is exact).
  if (std::fabs(a_rad) < kPi) return a_rad;
  // One turn off (pi < |a| < kOneTurn, the quotient of remainder then 1): a -+ 2 pi, which is
  // exact (Sterbenz: a is within a factor 2 of 2 pi), so it is remainder's own result (a
  // leader's unwrapped heading against a course in (-pi, pi] is often just past 6). But for
  // -2 pi itself, whose remainder is -0 where -2 pi + 2 pi is +0.
  if (a_rad > kPi && a_rad < kOneTurn) return a_rad - 2.0 * kPi;
  if (a_rad < -kPi && a_rad > -kOneTurn && a_rad != -2.0 * kPi) return a_rad + 2.0 * kPi;
  double w = std::remainder(a_rad, 2.0 * kPi);
  if (w <= -kPi) w += 2.0 * kPi;
  return w;
}

}  // namespace wingman::math
