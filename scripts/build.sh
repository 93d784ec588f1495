#!/usr/bin/env bash
# Configures and builds wingman into build/ (Release). Extra arguments go to cmake's configure.
set -euo pipefail
cd "$(dirname "$0")/.."
generator=()
command -v ninja >/dev/null 2>&1 && generator=(-G Ninja)
if [ ! -f build/CMakeCache.txt ]; then
  # clang by default (docs/ARCHITECTURE.md, "Build": the same bits as GCC, less CPU per run);
  # CXX (or -DCMAKE_CXX_COMPILER) chooses another compiler. A configured build/ keeps its own.
  if [ -z "${CXX:-}" ]; then
    export CXX=clang++
    export CC=${CC:-clang}
  fi
  cmake -S . -B build "${generator[@]}" -DCMAKE_BUILD_TYPE=Release "$@"
elif [ $# -gt 0 ]; then
  cmake -S . -B build "$@"
fi
cmake --build build --parallel "$(nproc)"
