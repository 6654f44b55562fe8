// Morton codes of centroids quantised in the centroid bounds: 30 bits (10 per axis) or 63 (21),
// optionally extended by a few bits of each primitive's size class (below).
#pragma once

#include <cstdint>
#include <type_traits>

#include "core/aabb.hpp"
#include "core/bits.hpp"
#include "core/cpu_features.hpp"
#include "core/sweep_box.hpp"

#if HLBVH_SIMD_SWEEP && defined(__SSE2__)
#include <emmintrin.h>
#define HLBVH_SIMD_MORTON 1
#if HLBVH_CPU_FEATURES
#define HLBVH_PDEP_MORTON 1  // BMI2 forms, where the CPU runs them fast: backend/cpu/morton_pdep.cpp
#endif
#endif

namespace hlbvh::core {

/// Spreads the low 10 bits of v so that there are two zero bits between each.
HLBVH_HD inline std::uint32_t spread_bits_10(std::uint32_t v) {
  v &= 0x3ffu;
  v = (v | (v << 16)) & 0x030000ffu;
  v = (v | (v << 8)) & 0x0300f00fu;
  v = (v | (v << 4)) & 0x030c30c3u;
  v = (v | (v << 2)) & 0x09249249u;
  return v;
}

/// Spreads the low 21 bits of v so that there are two zero bits between each.
HLBVH_HD constexpr std::uint64_t spread_bits_21(std::uint64_t v) {
  v &= 0x1fffffull;
  v = (v | (v << 32)) & 0x001f00000000ffffull;
  v = (v | (v << 16)) & 0x001f0000ff0000ffull;
  v = (v | (v << 8)) & 0x100f00f00f00f00full;
  v = (v | (v << 4)) & 0x10c30c30c30c30c3ull;
  v = (v | (v << 2)) & 0x1249249249249249ull;
  return v;
}

#ifndef __CUDA_ARCH__
namespace detail {
/// spread_bits_21 of every 11-bit value: on a CPU two lookups replace the five shift-or-mask
/// steps and their 64-bit constants (a device keeps the arithmetic: no table in its caches).
struct SpreadTable {
  std::uint64_t v[2048];
};
constexpr SpreadTable make_spread_table() {
  SpreadTable t{};
  for (std::uint32_t i = 0; i < 2048; ++i) t.v[i] = spread_bits_21(i);
  return t;
}
inline constexpr SpreadTable kSpreadTable = make_spread_table();
}  // namespace detail
#endif

/// spread_bits_21 of a value below 2^21, by the fastest means of the processor compiling it.
HLBVH_HD inline std::uint64_t spread_21(std::uint32_t v) {
#ifdef __CUDA_ARCH__
  return spread_bits_21(v);
#else
  return detail::kSpreadTable.v[v & 2047u] | detail::kSpreadTable.v[v >> 11] << 33;
#endif
}

/// Where a code carries its primitive's size class (extended Morton codes, after Vinkler,
/// Bittner and Havran 2017): `bits` bits just below the code's top `above` position bits, the
/// position bits below them shifted down by `bits` (their lowest `bits` dropped). With the class
/// as the last bits of the cluster key, a cell's primitives of very different sizes become
/// different clusters, which the SAH top level places apart, instead of one cluster whose
/// spatial-median bottom mixes a large triangle with many small ones.
struct SizeField {
  int bits = 0;       // 0: plain codes
  int shift = 0;      // the class's lowest bit in the code
  int exponent0 = 0;  // 127 - k: boxes whose largest half extent is at least 2^-k of the frame's are class 0
  std::uint64_t keep = 0;   // the code bits kept in place, above the field
  std::uint64_t below = 0;  // where the position bits shifted down by `bits` go
};

/// The size field of codes of `key_bits` bits whose top `cluster_bits` make a cluster key, of
/// which the last `size_bits` (b) are the class. The classes are set by the edge e of the cell
/// of the position bits above them (its longest, when they do not divide by three): boxes of
/// at least 2^b e, then classes that halve down to the last, below 2 e (one bit), e (two bits)
/// or e / 2 (three).
inline SizeField make_size_field(int key_bits, int cluster_bits, int size_bits) {
  if (size_bits <= 0) return {};
  const int above = cluster_bits - size_bits;
  const int shift = key_bits - cluster_bits;
  const int k = above / 3 - size_bits;  // class 0: at least 2^b cells' edge, 2^-k of the frame
  const std::uint64_t below = (std::uint64_t{1} << shift) - 1;
  const std::uint64_t field_and_below = (std::uint64_t{1} << (shift + size_bits)) - 1;
  return {size_bits, shift, 127 - k, ~field_and_below, below};
}

/// The quantisation of the centroid bounds: a point p maps to (p - lo) / (hi - lo) per axis,
/// computed on halves so that no intermediate overflows.
struct MortonFrame {
  Vec3 half_lo;   // lo / 2
  Vec3 inv_half;  // 1 / ((hi - lo) / 2) of the longest axis (halved k times on a stretched one), 0 if flat
  SizeField size;
};

/// Cubic cells: one scale for all axes (the largest extent). Stretching each axis to the unit
/// interval instead would make the cells of a flat scene (terrain) thin slabs, and the spatial
/// median would then split the flat axis first, which costs dearly in SAH. `stretch`, when given,
/// makes an axis's cells 2^k times longer (core/cell_stretch.hpp): its scale halved k times,
/// exactly.
HLBVH_HD inline MortonFrame make_morton_frame(const Aabb& centroid_bounds, SizeField size = {},
                                              const int* stretch = nullptr) {
  const Vec3 h = half_extent(centroid_bounds.lo, centroid_bounds.hi);
  const float inv = inverse_or_zero(max_f(h.x, max_f(h.y, h.z)));
  float scale[3] = {inv, inv, inv};
  if (stretch)
    for (int a = 0; a < 3; ++a) scale[a] = inv / static_cast<float>(1u << stretch[a]);
  return {{centroid_bounds.lo.x * 0.5f, centroid_bounds.lo.y * 0.5f, centroid_bounds.lo.z * 0.5f},
          {scale[0], scale[1], scale[2]},
          size};
}

/// The size class of a box whose largest half extent is `half_max`: from the binary exponent of
/// its ratio to the frame's half extent, so exact on every backend; 0 for the largest boxes,
/// 2^bits - 1 for the smallest (a point included).
HLBVH_HD inline std::uint32_t size_class(float half_max, const MortonFrame& f) {
  // The cubic scale: an axis is only ever stretched (smaller scale), and one never is.
  const float ratio = half_max * max_f(f.inv_half.x, max_f(f.inv_half.y, f.inv_half.z));
  // ratio in [2^-j, 2^-j+1) has biased exponent 127 - j: class j - k, clamped.
  const int last = (1 << f.size.bits) - 1;
  int level = f.size.exponent0 - static_cast<int>(float_bits(ratio) >> 23);
  level = level > 0 ? level : 0;
  level = level < last ? level : last;
  return static_cast<std::uint32_t>(level);
}

/// A plain code with the size class put in its field (SizeField).
template <class Key>
HLBVH_HD inline Key insert_size_class(Key code, std::uint32_t cls, const SizeField& s) {
  return (code & static_cast<Key>(s.keep)) | (static_cast<Key>(cls) << s.shift) |
         ((code >> s.bits) & static_cast<Key>(s.below));
}

/// Cell of coordinate c on one axis, in [0, 2^bits).
HLBVH_HD inline std::uint32_t quantize(float c, float half_lo, float inv_half, int bits) {
  const float t = (c * 0.5f - half_lo) * inv_half;  // in [0, 1] up to rounding
  const float cells = static_cast<float>(1u << bits);
  const float q = t * cells;
  const float max_cell = static_cast<float>((1u << bits) - 1u);
  // Clamped without branches (NaN goes to 0), so that the CPU compiler can vectorise the stage.
  const float c0 = q > 0.0f ? q : 0.0f;
  const float c1 = c0 < max_cell ? c0 : max_cell;
  return static_cast<std::uint32_t>(static_cast<std::int32_t>(c1));
}

HLBVH_HD inline std::uint32_t morton30(const Vec3& p, const MortonFrame& f) {
  const std::uint32_t x = quantize(p.x, f.half_lo.x, f.inv_half.x, 10);
  const std::uint32_t y = quantize(p.y, f.half_lo.y, f.inv_half.y, 10);
  const std::uint32_t z = quantize(p.z, f.half_lo.z, f.inv_half.z, 10);
  return (spread_bits_10(x) << 2) | (spread_bits_10(y) << 1) | spread_bits_10(z);
}

HLBVH_HD inline std::uint64_t morton63(const Vec3& p, const MortonFrame& f) {
  const std::uint32_t x = quantize(p.x, f.half_lo.x, f.inv_half.x, 21);
  const std::uint32_t y = quantize(p.y, f.half_lo.y, f.inv_half.y, 21);
  const std::uint32_t z = quantize(p.z, f.half_lo.z, f.inv_half.z, 21);
  return (spread_21(x) << 2) | (spread_21(y) << 1) | spread_21(z);
}

/// The code type's encoder, so stages can be written once for both widths.
template <class Key>
HLBVH_HD inline Key morton_code(const Vec3& p, const MortonFrame& f);
template <>
HLBVH_HD inline std::uint32_t morton_code<std::uint32_t>(const Vec3& p, const MortonFrame& f) {
  return morton30(p, f);
}
template <>
HLBVH_HD inline std::uint64_t morton_code<std::uint64_t>(const Vec3& p, const MortonFrame& f) {
  return morton63(p, f);
}

#if HLBVH_SIMD_MORTON
namespace detail {
/// The three 21-bit cells of the box's centroid in lanes 0-2, the centroid (SimdSweep's) and
/// the cells computed lane-wise: the same IEEE operations in the same order as centroid() and
/// quantize().
inline __m128i simd_cells21(const SimdSweep::Box& box, const MortonFrame& f) {
  const __m128 c = SimdSweep::centroid_point(box).lo;
  // Lane 3 gets frame zeros, so it computes 0 whatever the box holds there.
  const __m128 half_lo = _mm_setr_ps(f.half_lo.x, f.half_lo.y, f.half_lo.z, 0.0f);
  const __m128 inv_half = _mm_setr_ps(f.inv_half.x, f.inv_half.y, f.inv_half.z, 0.0f);
  const __m128 t = _mm_mul_ps(_mm_sub_ps(_mm_mul_ps(c, _mm_set1_ps(0.5f)), half_lo), inv_half);
  const __m128 q = _mm_mul_ps(t, _mm_set1_ps(static_cast<float>(1u << 21)));
  // max(q, 0) is q > 0 ? q : 0 (NaN to 0) and min(c0, m) is c0 < m ? c0 : m, as in quantize().
  const __m128 c0 = _mm_max_ps(q, _mm_setzero_ps());
  const __m128 c1 = _mm_min_ps(c0, _mm_set1_ps(static_cast<float>((1u << 21) - 1u)));
  return _mm_cvttps_epi32(c1);
}

/// The 63-bit code of the box's centroid from simd_cells21.
inline std::uint64_t simd_code63(const SimdSweep::Box& box, const MortonFrame& f) {
  const __m128i cell = simd_cells21(box, f);
  const auto x = static_cast<std::uint32_t>(_mm_cvtsi128_si32(cell));
  const auto y = static_cast<std::uint32_t>(_mm_cvtsi128_si32(_mm_shuffle_epi32(cell, _MM_SHUFFLE(1, 1, 1, 1))));
  const auto z = static_cast<std::uint32_t>(_mm_cvtsi128_si32(_mm_shuffle_epi32(cell, _MM_SHUFFLE(2, 2, 2, 2))));
  return (spread_21(x) << 2) | (spread_21(y) << 1) | spread_21(z);
}

#if HLBVH_PDEP_MORTON
/// Whether the CPU has BMI2 and runs its bit deposit in a few cycles (asked once): AMD's
/// processors before Zen 3 (family 0x19) run PDEP in microcode, tens to hundreds of cycles.
bool pdep_fast();
/// codes[i] = morton_code_of_box<std::uint64_t>(boxes[i], f) for i < n (with the size class
/// when f has a size field), each axis's cell spread by one PDEP instead of two table lookups
/// (backend/cpu/morton_pdep.cpp). Only where the CPU has BMI2.
void morton63_pdep(const Aabb* boxes, std::uint64_t* codes, std::uint32_t n, const MortonFrame& f);
#endif

/// The box's largest half extent, hi/2 - lo/2 as half_extent() computes it, over lanes 0-2
/// (lane 3 mixes two coordinates of the box and is left out).
inline float simd_half_max(const SimdSweep::Box& box) {
  const __m128 h = _mm_sub_ps(_mm_mul_ps(box.hi, _mm_set1_ps(0.5f)), _mm_mul_ps(box.lo, _mm_set1_ps(0.5f)));
  const __m128 yz = _mm_max_ss(_mm_shuffle_ps(h, h, _MM_SHUFFLE(1, 1, 1, 1)), _mm_shuffle_ps(h, h, _MM_SHUFFLE(2, 2, 2, 2)));
  return _mm_cvtss_f32(_mm_max_ss(h, yz));
}
}  // namespace detail
#endif

/// The code of a box's centroid, with the box's size class when the frame has a size field
/// (kSized = false: a stage that knows it has none skips the test). On the host (SSE2) the
/// 63-bit code's arithmetic runs lane-wise, with the same result.
template <class Key, bool kSized = true>
HLBVH_HD inline Key morton_code_of_box(const Aabb& b, const MortonFrame& f) {
#if HLBVH_SIMD_MORTON
  if constexpr (std::is_same_v<Key, std::uint64_t>) {
    const SimdSweep::Box box = SimdSweep::load(b);
    const std::uint64_t code = detail::simd_code63(box, f);
    if (!kSized || f.size.bits == 0) return code;
    return insert_size_class(code, size_class(detail::simd_half_max(box), f), f.size);
  }
#endif
  const Key code = morton_code<Key>(centroid(b), f);
  if (!kSized || f.size.bits == 0) return code;
  const Vec3 h = half_extent(b.lo, b.hi);
  return insert_size_class(code, size_class(max_f(h.x, max_f(h.y, h.z)), f), f.size);
}

}  // namespace hlbvh::core
