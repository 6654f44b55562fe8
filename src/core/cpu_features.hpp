// What the host CPU runs beyond the SSE2 baseline the library is compiled for, asked once each.
// The loops compiled for more (a target attribute on one function: backend/cpu/*_avx.cpp,
// morton_pdep.cpp) run only where these say so. Host only (GCC and Clang on x86-64).
#pragma once

#if defined(__x86_64__) && defined(__GNUC__) && !defined(__CUDACC__)
#define HLBVH_CPU_FEATURES 1

namespace hlbvh::core {

/// Whether the CPU and the OS run AVX.
inline bool cpu_has_avx() {
  // __builtin_cpu_init first: a build may run from a static constructor, before libgcc's own.
  static const bool avx = (__builtin_cpu_init(), __builtin_cpu_supports("avx") != 0);
  return avx;
}

/// Whether the CPU has BMI2 (PDEP, SHRX, ...), however fast it runs them.
inline bool cpu_has_bmi2() {
  static const bool bmi2 = (__builtin_cpu_init(), __builtin_cpu_supports("bmi2") != 0);
  return bmi2;
}

}  // namespace hlbvh::core
#endif
