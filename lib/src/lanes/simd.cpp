#include "wingman/simd.h"

#include <atomic>
#include <cstdlib>
#include <stdexcept>

namespace wingman {
namespace {

struct PathInfo {
  const char* name;
  int lanes;
};
constexpr PathInfo kPaths[] = {
    {"scalar", 1}, {"sse2", 2}, {"avx2", 4}, {"avx512", 8}};  // by SimdPath
constexpr SimdPath kAll[] = {SimdPath::kScalar, SimdPath::kSse2, SimdPath::kAvx2,
                             SimdPath::kAvx512};

const PathInfo& Info(SimdPath p) { return kPaths[static_cast<int>(p)]; }

SimdPath Widest() {
  SimdPath best = SimdPath::kSse2;
  for (SimdPath p : kAll) {
    if (SimdPathSupported(p)) best = p;
  }
  return best;
}

SimdPath FromEnvironment() {
  const char* env = std::getenv("WINGMAN_SIMD");
  if (env && *env) {
    const std::optional<SimdPath> p = ParseSimdPath(env);
    if (p && SimdPathSupported(*p)) return *p;
  }
  return Widest();  // a bad value is reported by SimdEnvironmentError (the CLI refuses it)
}

std::atomic<int>& Active() {
  static std::atomic<int> active{static_cast<int>(FromEnvironment())};
  return active;
}

}  // namespace

const char* SimdPathName(SimdPath p) { return Info(p).name; }

int SimdLanes(SimdPath p) { return Info(p).lanes; }

std::optional<SimdPath> ParseSimdPath(std::string_view name) {
  for (SimdPath p : kAll) {
    if (name == SimdPathName(p)) return p;
  }
  return std::nullopt;
}

bool ArithmeticSupported() {
  return __builtin_cpu_supports("fma") && __builtin_cpu_supports("avx2");
}

std::string ArithmeticError() {
  if (ArithmeticSupported()) return {};
  return "this CPU lacks FMA or AVX2, which wingman's deterministic arithmetic needs (SLEEF's "
         "FMA functions on every path: docs/MODEL.md, \"Arithmetic\")";
}

void CheckArithmetic() {
  if (!ArithmeticSupported()) throw std::runtime_error(ArithmeticError());
}

bool SimdPathSupported(SimdPath p) {
  if (!ArithmeticSupported()) return false;
  switch (p) {
    case SimdPath::kScalar:
    case SimdPath::kSse2:
      return true;
    case SimdPath::kAvx2:
      return __builtin_cpu_supports("avx2");
    case SimdPath::kAvx512:
      return __builtin_cpu_supports("avx512f");
  }
  return false;
}

std::vector<SimdPath> SupportedSimdPaths() {
  std::vector<SimdPath> out;
  for (SimdPath p : kAll) {
    if (SimdPathSupported(p)) out.push_back(p);
  }
  return out;
}

SimdPath ActiveSimdPath() {
  return static_cast<SimdPath>(Active().load(std::memory_order_relaxed));
}

void CheckSimdPath(SimdPath p) {
  if (!ArithmeticSupported()) throw std::invalid_argument(ArithmeticError());
  if (!SimdPathSupported(p)) {
    throw std::invalid_argument(std::string("SIMD path ") + SimdPathName(p) +
                                " is not supported by this CPU");
  }
}

void SetSimdPath(SimdPath p) {
  CheckSimdPath(p);
  Active().store(static_cast<int>(p), std::memory_order_relaxed);
}

std::string SimdEnvironmentError() {
  const char* env = std::getenv("WINGMAN_SIMD");
  if (!env || !*env) return {};
  const std::optional<SimdPath> p = ParseSimdPath(env);
  if (!p) {
    return std::string("WINGMAN_SIMD: expected scalar, sse2, avx2 or avx512, got '") + env + "'";
  }
  if (!SimdPathSupported(*p)) {
    return std::string("WINGMAN_SIMD: ") + env + ": this CPU cannot run it (it runs up to " +
           SimdPathName(Widest()) + ")";
  }
  return {};
}

}  // namespace wingman
