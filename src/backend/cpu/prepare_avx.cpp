// Prepare's triangle loop compiled for AVX, where the CPU has it: the same SSE intrinsics in
// their three-operand VEX encodings, which spare the loop the register copies that the
// two-operand forms need (the loop runs at a high IPC, so fewer instructions are less time).
// The same operations in the same order: the same boxes and bounds bit for bit (and no FMA:
// -ffp-contract=off, and the target is AVX without FMA). Only this function carries the
// target attribute, with everything it calls inlined into it (flatten), so no AVX code can run
// before the check.
#include "pipeline/prepare.hpp"

#if HLBVH_AVX_PREPARE
namespace hlbvh::pipeline {

bool prepare_avx_available() {
  // __builtin_cpu_init first: a build may run from a static constructor, before libgcc's own.
  static const bool avx = (__builtin_cpu_init(), __builtin_cpu_supports("avx") != 0);
  return avx;
}

__attribute__((target("avx"), flatten)) void summarize_triangles_avx(const TriangleSource& src, std::uint32_t b,
                                                                     std::uint32_t e, core::Aabb* boxes,
                                                                     PrepareSummary<core::SimdSweep::Box>& r,
                                                                     bool scattered) {
  summarize_triangles_any(src, b, e, boxes, r, scattered);
}

}  // namespace hlbvh::pipeline
#endif
