// Morton cells stretched along an axis where the primitives are long.
//
// The spatial median splits cells in half along each axis in turn. Where the primitives are
// typically much longer along one axis than along the others (a height field with noise above
// its vertex spacing, grass blades, long parallel pipes), halving along that axis below their
// length separates primitives whose boxes overlap anyway: the children are as large as the
// parent there, and the split only costs SAH. Cells that are 2^k times longer along such an axis
// (its coordinate scaled by 2^-k before quantisation, exact for a power of two) make the spatial
// median, and the clusters, cut across it k levels later.
//
// k comes from the mean binary logarithm of the primitives' extents along each axis, each
// relative to the primitive's own longest extent (so scale-free; floored at 2^-8 so that flat
// primitives count as thin, not as minus infinity): an axis whose mean exceeds the middle
// axis's by d gets k = floor(d + 1/4), at most kMaxCellStretch. Axes at or below the middle one
// are never stretched, so flat and evenly tessellated scenes keep cubic cells (stretching the
// short axes instead would make a terrain's cells flat slabs, split along the flat axis first).
// The logarithms are whole binary exponents and the sums are integers: every backend gets the
// same k from the same primitives.
#pragma once

#include <cstdint>

#include "core/aabb.hpp"
#include "core/bits.hpp"

namespace hlbvh::core {

/// The largest stretch of an axis's cells: 2^3 times the middle axis's.
inline constexpr int kMaxCellStretch = 3;

/// Sums of the primitives' relative log2 extents per axis (each in [-8, 0]), over `count`.
struct ExtentLogSum {
  std::int64_t sum[3];
  std::uint32_t count;
};

HLBVH_HD inline ExtentLogSum empty_extent_log_sum() { return {{0, 0, 0}, 0u}; }

HLBVH_HD inline ExtentLogSum merge(const ExtentLogSum& a, const ExtentLogSum& b) {
  return {{a.sum[0] + b.sum[0], a.sum[1] + b.sum[1], a.sum[2] + b.sum[2]}, a.count + b.count};
}

/// The binary exponent field of a non-negative finite float (0 for zero and subnormals).
HLBVH_HD inline int exponent_field(float f) { return static_cast<int>((float_bits(f) >> 23) & 0xffu); }

/// Adds one valid box: each axis's extent exponent less the box's largest, floored at -8.
HLBVH_HD inline void add_extent_logs(ExtentLogSum& s, const Aabb& b) {
  const int e[3] = {exponent_field(b.hi.x - b.lo.x), exponent_field(b.hi.y - b.lo.y), exponent_field(b.hi.z - b.lo.z)};
  const int top = e[0] > e[1] ? (e[0] > e[2] ? e[0] : e[2]) : (e[1] > e[2] ? e[1] : e[2]);
  for (int a = 0; a < 3; ++a) s.sum[a] += (e[a] > top - 8 ? e[a] : top - 8) - top;
  ++s.count;
}

/// Each axis's stretch k (its cells 2^k times the middle axis's edge), from the sums.
HLBVH_HD inline void cell_stretch(const ExtentLogSum& s, int k[3]) {
  k[0] = k[1] = k[2] = 0;
  if (s.count == 0) return;
  const std::int64_t* m = s.sum;
  // The middle of the three sums.
  const std::int64_t lo = m[0] < m[1] ? m[0] : m[1], hi = m[0] < m[1] ? m[1] : m[0];
  const std::int64_t mid = m[2] < lo ? lo : (m[2] > hi ? hi : m[2]);
  const std::int64_t n = s.count;
  for (int a = 0; a < 3; ++a) {
    const std::int64_t d = m[a] - mid;  // count times the difference of the means, >= 0 above the middle
    if (d <= 0) continue;
    const std::int64_t stretch = (4 * d + n) / (4 * n);  // floor(d / n + 1/4)
    k[a] = static_cast<int>(stretch < kMaxCellStretch ? stretch : kMaxCellStretch);
  }
}

}  // namespace hlbvh::core
