// What the host CPU runs beyond the SSE2 baseline the library is compiled for, asked once each.
// The loops compiled for more (a target attribute on one function: backend/cpu/*_avx.cpp,
// morton_pdep.cpp) run only where these say so. Host only (GCC and Clang on x86-64).
#pragma once

#if defined(__x86_64__) && defined(__GNUC__) && !defined(__CUDACC__)
#define HLBVH_CPU_FEATURES 1

#include <atomic>

namespace hlbvh::core {

namespace detail {
inline std::atomic<bool> baseline_only{false};
}  // namespace detail

/// Makes the checks below say no whatever the CPU has, so that the baseline (SSE2) forms run:
/// for tests that compare whole builds of both forms. Not for use while a build runs.
inline void use_baseline_cpu_only(bool on) { detail::baseline_only.store(on, std::memory_order_relaxed); }

/// Whether the CPU and the OS run AVX.
inline bool cpu_has_avx() {
  // __builtin_cpu_init first: a build may run from a static constructor, before libgcc's own.
  static const bool avx = (__builtin_cpu_init(), __builtin_cpu_supports("avx") != 0);
  return avx && !detail::baseline_only.load(std::memory_order_relaxed);
}

/// Whether the CPU has BMI2 (PDEP, SHRX, ...), however fast it runs them.
inline bool cpu_has_bmi2() {
  static const bool bmi2 = (__builtin_cpu_init(), __builtin_cpu_supports("bmi2") != 0);
  return bmi2 && !detail::baseline_only.load(std::memory_order_relaxed);
}

}  // namespace hlbvh::core
#endif
