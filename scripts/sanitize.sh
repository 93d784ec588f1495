#!/usr/bin/env bash
# Sanitizer builds, each in a directory of its own, then the tests under them.
#   bash scripts/sanitize.sh asan [CTEST_REGEX]  GCC, ASan + UBSan (build-asan/); default: every
#                                                test but MPI
#   bash scripts/sanitize.sh tsan [CTEST_REGEX]  clang, TSan with LLVM's OpenMP and its Archer
#                                                tool (build-tsan/); default: the threaded tests
#   bash scripts/sanitize.sh MODE --ci [REGEX]   the scope .ci/run affords, in build-MODE-ci/: no
#                                                MPI helper (no MPI test runs under a sanitizer),
#                                                line tables only (reports keep file:line), and
#                                                for tsan the default selection but the two
#                                                StoreFaults tests that fly 2,000-run campaigns
#                                                in three commands (half the CPU; the path of a
#                                                write refused in the writer thread stays)
# Any sanitizer report fails the test it comes from (halt_on_error / no recovery).
set -euo pipefail
cd "$(dirname "$0")/.."
mode=${1:?usage: sanitize.sh asan|tsan [--ci] [CTEST_REGEX]}
shift
ci=0
if [ "${1:-}" = --ci ]; then
  ci=1
  shift
fi
generator=()
command -v ninja >/dev/null 2>&1 && generator=(-G Ninja)
# -O1: the sanitizers' usual level; at -O2 ASan makes the Eigen-heavy sources compile for
# many minutes each.
debug=-g
common=(-DCMAKE_BUILD_TYPE=RelWithDebInfo -DWINGMAN_BUILD_BENCH=OFF)
suffix=
ci_exclude=
if [ $ci = 1 ]; then
  suffix=-ci
  # -g1 (GCC) and -gline-tables-only (clang): the line tables and function names a report's
  # stack needs, without the types and variables a debugger wants.
  if [ "$mode" = tsan ]; then debug=-gline-tables-only; else debug=-g1; fi
  common+=(-DCMAKE_DISABLE_FIND_PACKAGE_MPI=ON)
  ci_exclude='|StoreFaults\.(AStoreAtItsSizeLimit|AFileSystemThatFillsUp)'
fi
common+=("-DCMAKE_CXX_FLAGS_RELWITHDEBINFO=-O1 $debug")
case "$mode" in
  asan)
    dir=build-asan$suffix
    filter=${1:-.}
    exclude='(^|\.)Mpi|MPI'
    cmake -S . -B $dir "${generator[@]}" "${common[@]}" -DWINGMAN_SANITIZE=address >/dev/null
    export ASAN_OPTIONS=detect_leaks=1:abort_on_error=1
    export UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1
    ;;
  tsan)
    # GCC's libgomp is not built with TSan: every OpenMP barrier would be reported as a race
    # (false positives). LLVM's libomp with the Archer tool tells TSan about OpenMP's
    # synchronisation, so what TSan reports is real; no suppressions are used. Archer asks for
    # ignore_noninstrumented_modules (accesses inside libomp itself are not ours to check).
    # The threaded tests: the runner at 1 and 2 threads, shards, resume, injected faults,
    # crash recovery, SIGINT and SIGKILL; the tuner's batches, optimisers and killed jobs; the
    # store, its writer thread and its faults; the live server and its Ctrl-C. They fork while
    # the forking process has one thread, and the child execs a TSan build of the program (a
    # report exits 66) or flies one isolated run alone. MPI is left out (OpenMPI and mpiexec
    # are not instrumented).
    dir=build-tsan$suffix
    filter=${1:-'Runner|Tune|Evaluator|Batch|Thread|Store|Live'}
    exclude="(^|\\.)Mpi|MPI$ci_exclude"
    cmake -S . -B $dir "${generator[@]}" "${common[@]}" -DCMAKE_CXX_COMPILER=clang++ \
      -DWINGMAN_SANITIZE=thread >/dev/null
    archer=$(find /usr/lib/llvm-*/lib -name libarcher.so | sort -V | tail -1)
    if [ -z "$archer" ]; then
      echo "sanitize.sh: libarcher.so not found (apt-get install libomp-dev)" >&2
      exit 2
    fi
    export OMP_TOOL_LIBRARIES=$archer
    export TSAN_OPTIONS=halt_on_error=1:second_deadlock_stack=1:ignore_noninstrumented_modules=1
    ;;
  *)
    echo "sanitize.sh: expected asan or tsan, got $mode" >&2
    exit 2
    ;;
esac
nice -n 5 cmake --build $dir --parallel "$(nproc)"
ctest --test-dir $dir --output-on-failure --parallel "$(nproc)" -R "$filter" -E "$exclude"
