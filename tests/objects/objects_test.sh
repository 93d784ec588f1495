#!/usr/bin/env bash
# Two properties of the built objects that no unit test can see (docs/MODEL.md, "Arithmetic";
# docs/ARCHITECTURE.md, "The step in lanes"):
#  1. The simulation library calls no inexact libm function: every transcendental result goes
#     through SLEEF (wingman/math.h), so a run's bits do not depend on the machine's glibc.
#  2. Each SIMD kernel object defines no inline (weak) code but its own path's: nothing built
#     for AVX-512 can be picked by the linker for another path.
# Usage: objects_test.sh CORE_ARCHIVE
set -euo pipefail
archive=$1
libm='^(sin|cos|tan|sincos|exp|exp2|expm1|log|log2|log10|log1p|pow|hypot|atan|atan2|asin|acos|sinh|cosh|tanh|asinh|acosh|atanh|erf|erfc|cbrt|lgamma|tgamma)[fl]?$'
status=0
symbols=$(nm -C "$archive")
# The LQR object (SLICOT with the reference LAPACK and BLAS, lib/CMakeLists.txt) is Netlib's
# Fortran and keeps its own log, log10 and logf calls (scaling exponents in the LAPACK
# routines SB02MD uses), as it did when the archives were linked apart: it is the one member
# let through, by name.
calls=$(nm -A --undefined-only "$archive" | awk '{print $1, $NF}' | awk -v re="$libm" '$2 ~ re' |
        grep -v '^[^ ]*:wingman_lqr_slicot\.o: ' || true)
if [ -n "$calls" ]; then
  echo "FAIL: the simulation library calls libm directly (use wingman/math.h):"
  echo "$calls"
  status=1
fi
for path in sse2:sse2 avx2:avx2 avx512:avx512f; do
  member=lanes_${path%%:*}.cpp.o
  arch=${path##*:}
  weak=$(printf '%s\n' "$symbols" | awk -v m="$member:" '$0 == m {on=1; next} /:$/ {on=0} on' |
         awk '$2 == "W" || $2 == "V" {sub(/^[^ ]+ [^ ]+ /, ""); print}' |
         grep -v -e "DW.ref.__gxx_personality_v0" -e "xsimd::$arch>" || true)
  if [ -n "$weak" ]; then
    echo "FAIL: $member defines inline code shared with other paths:"
    echo "$weak"
    status=1
  fi
  if ! printf '%s\n' "$symbols" | grep -F "StepLanes<xsimd::batch<double, xsimd::$arch> >" >/dev/null; then
    echo "FAIL: no $arch kernel in $archive"
    status=1
  fi
done
[ $status -eq 0 ] && echo "ok: no libm calls; each SIMD kernel object holds its own path's code only"
exit $status
