#!/usr/bin/env bash
# Builds the config loaders' libFuzzer target (clang, ASan + UBSan, every library instrumented)
# into build-fuzz/ and runs it for SECONDS (default 60) from the shipped configs and the
# bad-input corpus as seeds. Any crash, hang (-timeout: 25 s for one input), memory blow-up, uncaught exception
# other than a located ConfigError, or sanitizer report fails (exit status non-zero; the input
# is written as build-fuzz/crash-* / timeout-* / oom-*).
#   bash scripts/fuzz.sh [SECONDS]
set -euo pipefail
cd "$(dirname "$0")/.."
seconds=${1:-60}
generator=()
command -v ninja >/dev/null 2>&1 && generator=(-G Ninja)
if [ ! -f build-fuzz/CMakeCache.txt ]; then
  cmake -S . -B build-fuzz "${generator[@]}" -DCMAKE_BUILD_TYPE=RelWithDebInfo \
    -DCMAKE_CXX_COMPILER=clang++ -DWINGMAN_FUZZ=ON -DWINGMAN_BUILD_TESTS=OFF \
    -DWINGMAN_BUILD_BENCH=OFF >/dev/null
fi
cmake --build build-fuzz --target wingman_fuzz_loaders --parallel "$(nproc)"

# Seeds: each file with the byte that picks its loader (0 scenario, 1 campaign, 2 job) in front.
seeds=build-fuzz/seeds
corpus=build-fuzz/corpus
rm -rf "$seeds"
mkdir -p "$seeds" "$corpus"
seed() {  # seed SELECTOR FILE...
  local sel=$1
  shift
  for f in "$@"; do
    { printf "\\x$sel"; cat "$f"; } >"$seeds/$sel-$(basename "$(dirname "$f")")-$(basename "$f")"
  done
}
seed 00 configs/paper/*.yaml tests/data/mc-scenario.yaml tests/data/bad/scenarios/*.yaml
seed 01 configs/campaigns/*.yaml tests/data/mc-campaign.yaml tests/data/bad/campaigns/*.yaml
seed 02 configs/tuning/*.yaml tests/data/tune-job.yaml tests/data/bad/jobs/*.yaml

cd build-fuzz
exec ./fuzz/wingman_fuzz_loaders corpus seeds -max_total_time="$seconds" -timeout=25 \
  -rss_limit_mb=2048 -print_final_stats=1
