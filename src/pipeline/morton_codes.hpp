// Stage 2, morton: a code per valid primitive from its centroid in the centroid bounds (and its
// size class, when Options::size_bits asks for one), in cells stretched along an axis where the
// primitives are long (Options::fit_cells, core/cell_stretch.hpp).
#pragma once

#include <type_traits>

#include "core/cell_stretch.hpp"
#include "core/morton.hpp"
#include "pipeline/build_state.hpp"

namespace hlbvh::pipeline {

/// The extent statistic reads every primitive of small scenes, else this many consecutive
/// primitives of every kSampleStride: one in 16, in runs that stream through the cache.
inline constexpr std::uint32_t kSampleRun = 64;
inline constexpr std::uint32_t kSampleStride = 1024;

/// Each axis's cell stretch from the boxes' relative extents (integer sums: the same on every
/// backend).
template <class B>
void fit_cell_stretch(B& be, const core::Aabb* bx, std::uint32_t n, int stretch[3]) {
  const std::uint32_t stride = n <= 16 * kSampleStride ? kSampleRun : kSampleStride;
  const std::uint32_t runs = (n + stride - 1) / stride;
  const core::ExtentLogSum sum = be.reduce(
      runs, core::empty_extent_log_sum(),
      [=] HLBVH_LAMBDA(std::uint32_t r) {
        core::ExtentLogSum s = core::empty_extent_log_sum();
        const std::uint32_t begin = r * stride, end = begin + kSampleRun < n ? begin + kSampleRun : n;
        for (std::uint32_t i = begin; i < end; ++i) core::add_extent_logs(s, bx[i]);
        return s;
      },
      [] HLBVH_LAMBDA(const core::ExtentLogSum& a, const core::ExtentLogSum& b) { return core::merge(a, b); });
  core::cell_stretch(sum, stretch);
}

/// Primitives per call of the host's bit-deposit loop.
inline constexpr std::uint32_t kPdepChunk = 2048;

template <class B, class Key>
void compute_morton_codes(B& be, BuildState<B, Key>& s) {
  s.codes = be.template alloc<Key>(s.n);
  const core::Aabb* bx = s.boxes.data();
  for (int& k : s.cell_stretch) k = 0;
  if (s.params.fit_cells) fit_cell_stretch(be, bx, s.n, s.cell_stretch);
  const core::MortonFrame frame = core::make_morton_frame(
      s.centroid_bounds, core::make_size_field(s.params.morton_bits, s.params.cluster_bits, s.params.size_bits),
      s.cell_stretch);
  Key* codes = s.codes.data();
#if HLBVH_PDEP_MORTON
  // The host's 63-bit codes by bit deposit where the CPU runs it fast: the same codes.
  if constexpr (std::is_same_v<typename B::Sweep, core::SimdSweep> && std::is_same_v<Key, std::uint64_t>) {
    if (core::detail::pdep_fast()) {
      constexpr std::uint32_t K = kPdepChunk;
      const std::uint32_t n = s.n;
      be.for_each((n + K - 1) / K, [=](std::uint32_t c) {
        core::detail::morton63_pdep(bx + c * K, codes + c * K, n - c * K < K ? n - c * K : K, frame);
      }, 1);
      return;
    }
  }
#endif
  // Two loops rather than a test per code: plain codes (the default) pay nothing for the field.
  if (frame.size.bits == 0)
    be.for_each(s.n, [=] HLBVH_LAMBDA(std::uint32_t i) { codes[i] = core::morton_code_of_box<Key, false>(bx[i], frame); });
  else
    be.for_each(s.n, [=] HLBVH_LAMBDA(std::uint32_t i) { codes[i] = core::morton_code_of_box<Key, true>(bx[i], frame); });
}

}  // namespace hlbvh::pipeline
