// Morton codes of centroids quantised in the centroid bounds: 30 bits (10 per axis) or 63 (21).
#pragma once

#include <cstdint>

#include "core/aabb.hpp"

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
HLBVH_HD inline std::uint64_t spread_bits_21(std::uint64_t v) {
  v &= 0x1fffffull;
  v = (v | (v << 32)) & 0x001f00000000ffffull;
  v = (v | (v << 16)) & 0x001f0000ff0000ffull;
  v = (v | (v << 8)) & 0x100f00f00f00f00full;
  v = (v | (v << 4)) & 0x10c30c30c30c30c3ull;
  v = (v | (v << 2)) & 0x1249249249249249ull;
  return v;
}

/// The quantisation of the centroid bounds: a point p maps to (p - lo) / (hi - lo) per axis,
/// computed on halves so that no intermediate overflows.
struct MortonFrame {
  Vec3 half_lo;   // lo / 2
  Vec3 inv_half;  // 1 / ((hi - lo) / 2), 0 on a flat axis
};

/// Cubic cells: one scale for all axes (the largest extent). Stretching each axis to the unit
/// interval instead would make the cells of a flat scene (terrain) thin slabs, and the spatial
/// median would then split the flat axis first, which costs dearly in SAH.
HLBVH_HD inline MortonFrame make_morton_frame(const Aabb& centroid_bounds) {
  const Vec3 h = half_extent(centroid_bounds.lo, centroid_bounds.hi);
  const float inv = inverse_or_zero(max_f(h.x, max_f(h.y, h.z)));
  return {{centroid_bounds.lo.x * 0.5f, centroid_bounds.lo.y * 0.5f, centroid_bounds.lo.z * 0.5f},
          {inv, inv, inv}};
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
  const std::uint64_t x = quantize(p.x, f.half_lo.x, f.inv_half.x, 21);
  const std::uint64_t y = quantize(p.y, f.half_lo.y, f.inv_half.y, 21);
  const std::uint64_t z = quantize(p.z, f.half_lo.z, f.inv_half.z, 21);
  return (spread_bits_21(x) << 2) | (spread_bits_21(y) << 1) | spread_bits_21(z);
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

}  // namespace hlbvh::core
