#!/usr/bin/env bash
# The second compiler's bits (docs/ARCHITECTURE.md, "Build"): builds wingman and wingman-mc with
# GCC into build-gcc/ (warnings as errors), then checks that they give the main build's bits:
# each store given as STORE:FRACTION is replayed (`wingman verify --replay FRACTION`: every run
# of the sample re-flown, each stored figure compared bit for bit), and each trace given as
# SCENARIO=CSV is flown again and compared byte for byte. Exits non-zero on any difference.
#
# usage: scripts/gcc-bits.sh STORE:FRACTION | SCENARIO=CSV...
set -euo pipefail
cd "$(dirname "$0")/.."
[ $# -gt 0 ] || { echo "gcc-bits: nothing to compare (usage: STORE:FRACTION | SCENARIO=CSV...)" >&2; exit 2; }
# A configured build's compiler (CMake's id: GNU, Clang), empty for none.
compiler() {
  sed -n 's/^set(CMAKE_CXX_COMPILER_ID "\(.*\)")$/\1/p' "$1"/CMakeFiles/*/CMakeCXXCompiler.cmake \
    2>/dev/null | head -1
}
# GCC against the main build's compiler: comparing GCC with GCC would prove nothing.
if [ "$(compiler build)" = GNU ]; then
  echo "gcc-bits: build/ is a GCC build itself (reconfigure it: rm -rf build)" >&2
  exit 2
fi
generator=()
command -v ninja >/dev/null 2>&1 && generator=(-G Ninja)
if [ "$(compiler build-gcc)" != GNU ]; then
  rm -rf build-gcc
  CC=gcc CXX=g++ cmake -S . -B build-gcc "${generator[@]}" -DCMAKE_BUILD_TYPE=Release \
    -DWINGMAN_WERROR=ON -DWINGMAN_BUILD_TESTS=OFF -DWINGMAN_BUILD_BENCH=OFF >/dev/null
fi
if ! cmake --build build-gcc --target wingman wingman-mc --parallel "$(nproc)" \
  >build-gcc/gcc-bits-build.log 2>&1; then
  tail -40 build-gcc/gcc-bits-build.log >&2
  echo "gcc-bits: the GCC build failed (build-gcc/gcc-bits-build.log)" >&2
  exit 1
fi
wm=./build-gcc/cli/wingman
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
for arg in "$@"; do
  case $arg in
    *=*)
      scenario=${arg%%=*} csv=${arg#*=}
      $wm sim "$scenario" --trace "$tmp/trace.csv" >/dev/null
      if ! cmp -s "$tmp/trace.csv" "$csv"; then
        echo "gcc-bits: $scenario: the GCC build's trace differs from $csv" >&2
        exit 1
      fi
      echo "gcc-bits: $scenario: trace identical ($(wc -l <"$csv") lines)"
      ;;
    *:*)
      store=${arg%:*} fraction=${arg##*:}
      $wm verify "$store" --replay "$fraction" | sed "s|^|gcc-bits: |"
      ;;
    *)
      echo "gcc-bits: expected STORE:FRACTION or SCENARIO=CSV, got '$arg'" >&2
      exit 2
      ;;
  esac
done
