// The top level's two hottest loops with AVX, where the CPU has it: the small top tasks'
// nearest-neighbour pass (pipeline/top_small.hpp), an item's kTopMergeRadius right neighbours
// in one vector instead of two SSE vectors of four, and a depth-first top task's binning
// (pipeline/top_block.hpp), a bin's box in one register. Every lane does the SSE forms' IEEE
// operations in the same order and the ties resolve the same way, so the results are theirs
// bit for bit (tests/test_top_small.cpp compares them). Only these two functions are compiled
// for AVX (a target attribute, not a flag on the file: nothing else here may use AVX before
// the check), and they run only where the CPU and the OS have AVX. Selections are
// and/andnot/or: GCC turned a blend of constants into a branch per lane, which made the pass
// 27% slower than the SSE one.
#include "pipeline/top_small.hpp"

#if HLBVH_AVX_CLUSTERING
#include <immintrin.h>

#include <cfloat>
#include <cstdint>

namespace hlbvh::pipeline::simd_clustering {

__attribute__((target("avx"))) void find_nearest_wide(const WideItems& it, std::uint32_t n, float inv_scale) {
  static_assert(kTopMergeRadius == 8, "one vector of eight neighbours");
  for (std::uint32_t i = 0; i < n + kTopMergeRadius; ++i) it.best[i] = FLT_MAX;
  const __m256 scale = _mm256_set1_ps(inv_scale);
  for (std::uint32_t i = 0; i + 1 < n; ++i) {
    const std::uint32_t j0 = i + 1;
    __m256 e[3];
    for (int a = 0; a < 3; ++a) {
      const __m256 hi = _mm256_max_ps(_mm256_loadu_ps(it.hi[a] + j0), _mm256_set1_ps(it.hi[a][i]));
      const __m256 lo = _mm256_min_ps(_mm256_loadu_ps(it.lo[a] + j0), _mm256_set1_ps(it.lo[a][i]));
      e[a] = _mm256_mul_ps(_mm256_sub_ps(hi, lo), scale);
    }
    const __m256 area =
        _mm256_add_ps(_mm256_add_ps(_mm256_mul_ps(e[0], e[1]), _mm256_mul_ps(e[1], e[2])), _mm256_mul_ps(e[2], e[0]));
    const __m256 d = _mm256_sub_ps(area, _mm256_add_ps(_mm256_set1_ps(it.own[i]), _mm256_loadu_ps(it.own + j0)));
    // The distances above are the SSE pass's; now the neighbours' side: item i becomes the
    // nearest of each neighbour it is strictly nearer to than that one's best so far.
    const __m256 bj = _mm256_loadu_ps(it.best + j0);
    const __m256 win = _mm256_cmp_ps(d, bj, _CMP_LT_OQ);
    _mm256_storeu_ps(it.best + j0, _mm256_or_ps(_mm256_and_ps(win, d), _mm256_andnot_ps(win, bj)));
    float* nearest_bits = reinterpret_cast<float*>(it.nearest + j0);
    const __m256 iv = _mm256_castsi256_ps(_mm256_set1_epi32(static_cast<int>(i)));
    const __m256 nj = _mm256_loadu_ps(nearest_bits);
    _mm256_storeu_ps(nearest_bits, _mm256_or_ps(_mm256_and_ps(win, iv), _mm256_andnot_ps(win, nj)));
    // This item's side: the smallest distance, at the lowest position that reaches it; it
    // replaces the best of the left neighbours (lower positions) only when strictly nearer.
    __m128 m = _mm_min_ps(_mm256_castps256_ps128(d), _mm256_extractf128_ps(d, 1));
    m = _mm_min_ps(m, _mm_shuffle_ps(m, m, _MM_SHUFFLE(2, 3, 0, 1)));
    m = _mm_min_ps(m, _mm_shuffle_ps(m, m, _MM_SHUFFLE(1, 0, 3, 2)));
    // The lanes hold the neighbours in increasing position, so the lowest position at the
    // minimum is the lowest set bit of the lanes that equal it (one bit more past the eight:
    // none equals a NaN minimum, which keep_if_nearer then never keeps).
    const int at_min = _mm256_movemask_ps(_mm256_cmp_ps(d, _mm256_set_m128(m, m), _CMP_EQ_OQ)) | 0x100;
    keep_if_nearer(it.best, it.nearest, i, m, j0 + static_cast<std::uint32_t>(__builtin_ctz(static_cast<unsigned>(at_min))));
  }
}

__attribute__((target("avx"))) void bin_wide(const std::uint32_t* perm, const core::Aabb* cluster_box,
                                               const std::uint32_t* cluster_prims, std::uint32_t begin,
                                               std::uint32_t end, std::uint32_t stride, const core::BinFrame& frame,
                                               core::Bin* bins) {
  // A bin is (-lo, hi) in one register: max(-a, -b) is -min(a, b) exactly, so one max does
  // the SSE form's min and max. The operands keep the SSE form's order (the bin second), and
  // the boxes hold no -0 (the sources make it +0), so even the zeros are the same.
  const int nb = frame.bins;
  const __m256 sign = _mm256_castsi256_ps(_mm256_setr_epi32(INT32_MIN, INT32_MIN, INT32_MIN, INT32_MIN, 0, 0, 0, 0));
  __m256 even[3 * core::kMaxBins], odd[3 * core::kMaxBins];
  // Counts per set too: neighbours fall into the same bins, and one array of counts made
  // every increment wait for the previous item's store.
  std::uint32_t even_count[3 * core::kMaxBins], odd_count[3 * core::kMaxBins];
  const __m256 empty = _mm256_xor_ps(_mm256_castps128_ps256(_mm_set1_ps(FLT_MAX)), sign);
  const __m256 empty_bin = _mm256_insertf128_ps(empty, _mm_set1_ps(-FLT_MAX), 1);
  for (int i = 0; i < 3 * nb; ++i) {
    even[i] = odd[i] = empty_bin;
    even_count[i] = odd_count[i] = 0;
  }
  // Each axis's bins and counts follow the previous axis's: a cell plus (0, nb, 2 nb) is its
  // slot.
  const __m128i axis_base = _mm_setr_epi32(0, nb, 2 * nb, 0);
  auto bin_one = [&](__m256* set, std::uint32_t* count, std::uint32_t p) __attribute__((target("avx"))) {
    const std::uint32_t c = perm[p];
    const core::SimdSweep::Box box = core::SimdSweep::load(cluster_box[c]);
    const __m128i cell = core::bin_cells_simd(frame, core::SimdSweep::centroid_point(box).lo);  // bin_indices_of_box
    const __m128i slot = _mm_add_epi32(cell, axis_base);
    const __m256 item = _mm256_xor_ps(_mm256_insertf128_ps(_mm256_castps128_ps256(box.lo), box.hi, 1), sign);
    const std::uint32_t w = cluster_prims[c];
    const int s0 = _mm_cvtsi128_si32(slot), s1 = _mm_extract_epi32(slot, 1), s2 = _mm_extract_epi32(slot, 2);
    set[s0] = _mm256_max_ps(item, set[s0]);
    set[s1] = _mm256_max_ps(item, set[s1]);
    set[s2] = _mm256_max_ps(item, set[s2]);
    count[s0] += w;
    count[s1] += w;
    count[s2] += w;
  };
  std::uint32_t p = begin;
  for (; p + stride < end; p += 2 * stride) {
    bin_one(even, even_count, p);
    bin_one(odd, odd_count, p + stride);
  }
  if (p < end) bin_one(even, even_count, p);
  for (int i = 0; i < 3 * nb; ++i) {
    const __m256 m = _mm256_xor_ps(_mm256_max_ps(odd[i], even[i]), sign);
    const core::SimdSweep::Box box{_mm256_castps256_ps128(m), _mm256_extractf128_ps(m, 1)};
    bins[i] = {core::SimdSweep::aabb(box), even_count[i] + odd_count[i]};
  }
}

}  // namespace hlbvh::pipeline::simd_clustering
#endif
