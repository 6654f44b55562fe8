// Prepare's triangle loop compiled for AVX, where the CPU has it: the same SSE intrinsics in
// their three-operand VEX encodings, which spare the loop the register copies that the
// two-operand forms need (the loop runs at a high IPC, so fewer instructions are less time).
// The same operations in the same order: the same boxes and bounds bit for bit (and no FMA:
// -ffp-contract=off, and the target is AVX without FMA). Only this function carries the
// target attribute: what it inlines (flatten: the loops and their helpers) is compiled for AVX
// inside it, what it still calls out of line (the careful loop for bad triangles) stays
// baseline code, so no AVX instruction runs unless the check passed.
#include "pipeline/prepare.hpp"

#if HLBVH_AVX_PREPARE
namespace hlbvh::pipeline {

__attribute__((target("avx"), flatten)) void summarize_triangles_avx(const TriangleSource& src, std::uint32_t b,
                                                                     std::uint32_t e, core::Aabb* boxes,
                                                                     PrepareSummary<core::SimdSweep::Box>& r,
                                                                     bool scattered) {
  summarize_triangles_any(src, b, e, boxes, r, scattered);
}

}  // namespace hlbvh::pipeline
#endif
