#pragma once
/// Which instruction set the aircraft stage steps its lanes with (docs/ARCHITECTURE.md, "The
/// step in lanes"). Every path executes the same IEEE operations in each lane, so they all
/// give the same bits (tested); the choice changes only the speed. The default is the widest
/// path this CPU runs, or the one the environment variable WINGMAN_SIMD names.

#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace wingman {

enum class SimdPath { kScalar, kSse2, kAvx2, kAvx512 };

/// scalar, sse2, avx2, avx512.
[[nodiscard]] const char* SimdPathName(SimdPath p);
/// The lanes a path steps at once: 1, 2, 4, 8.
[[nodiscard]] int SimdLanes(SimdPath p);
[[nodiscard]] std::optional<SimdPath> ParseSimdPath(std::string_view name);
/// This CPU can run wingman's arithmetic: SLEEF's deterministic FMA functions (wingman/math.h),
/// which every path calls, need FMA and AVX2 (x86-64-v3: Intel since 2013, AMD since 2015).
[[nodiscard]] bool ArithmeticSupported();
/// Empty when ArithmeticSupported, else the message saying what this CPU lacks.
[[nodiscard]] std::string ArithmeticError();
/// Throws std::runtime_error with ArithmeticError's message when this CPU cannot run wingman's
/// arithmetic (Prepare, Simulate and SimulateBatch call it first, so that a library caller gets
/// an error where the first transcendental call would stop on an illegal instruction).
void CheckArithmetic();
/// This CPU can run the path (scalar and sse2 whenever ArithmeticSupported).
[[nodiscard]] bool SimdPathSupported(SimdPath p);
/// Every path this CPU can run, narrowest first.
[[nodiscard]] std::vector<SimdPath> SupportedSimdPaths();

/// The path in use. At first use: WINGMAN_SIMD when set, else the widest supported path.
[[nodiscard]] SimdPath ActiveSimdPath();
/// Throws std::invalid_argument, naming the path, when this CPU cannot run it.
void CheckSimdPath(SimdPath p);
/// Makes `p` the path in use (every thread). Throws as CheckSimdPath.
void SetSimdPath(SimdPath p);
/// Checks WINGMAN_SIMD: empty when unset or valid, else the message naming the variable, the
/// value and what was expected (or that this CPU cannot run it).
[[nodiscard]] std::string SimdEnvironmentError();

}  // namespace wingman
