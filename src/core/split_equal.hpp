// Splitting a range whose Morton codes are all equal: the codes say nothing more, so fit a new
// grid to the range (Embree re-quantises in the same situation) and take its first split, the
// spatial median of the widest axis of the centroid bounds.
#pragma once

#include <cstdint>

#include "core/aabb.hpp"

namespace hlbvh::core {

/// The bounds of the centroids of boxes [begin, end).
HLBVH_HD inline Aabb centroid_bounds(const Aabb* boxes, std::uint32_t begin, std::uint32_t end) {
  Aabb cb = empty_box();
  for (std::uint32_t k = begin; k < end; ++k) cb = merge(cb, centroid(boxes[k]));
  return cb;
}

/// Partitions [begin, end) of the sorted arrays in place (ids and boxes together) around the
/// spatial median of `cb`, the exact bounds of the range's centroids, and returns the first
/// index of the right side, or 0 when every centroid is the same point. `child_cb` receives the
/// exact centroid bounds of the two sides (min/max, so the same as a fresh pass over each), which
/// lets a caller that recurses skip that pass. Serial and deterministic: one thread owns the range.
HLBVH_HD inline std::uint32_t split_equal_codes_in(std::uint32_t* ids, Aabb* boxes, std::uint32_t begin,
                                                   std::uint32_t end, const Aabb& cb, Aabb child_cb[2]) {
  const Vec3 h = half_extent(cb.lo, cb.hi);
  const int axis = (h.x >= h.y && h.x >= h.z) ? 0 : (h.y >= h.z ? 1 : 2);
  if (!(get(h, axis) > 0.0f)) return 0u;
  const float mid = get(cb.lo, axis) * 0.5f + get(cb.hi, axis) * 0.5f;
  Aabb left = empty_box(), right = empty_box();
  // Hoare partition: left holds centroids below mid.
  std::uint32_t i = begin, j = end;
  while (true) {
    while (i < j) {
      const Vec3 c = centroid(boxes[i]);
      if (!(get(c, axis) < mid)) break;
      left = merge(left, c);
      ++i;
    }
    while (i < j) {
      const Vec3 c = centroid(boxes[j - 1]);
      if (get(c, axis) < mid) break;
      right = merge(right, c);
      --j;
    }
    if (i >= j) break;
    const std::uint32_t tid = ids[i];
    ids[i] = ids[j - 1];
    ids[j - 1] = tid;
    const Aabb tb = boxes[i];
    boxes[i] = boxes[j - 1];
    boxes[j - 1] = tb;
    left = merge(left, centroid(boxes[i]));
    right = merge(right, centroid(boxes[j - 1]));
    ++i;
    --j;
  }
  child_cb[0] = left;
  child_cb[1] = right;
  // Rounding can leave a side empty when the extent is a few ulps: then there is no split.
  return (i == begin || i == end) ? 0u : i;
}

}  // namespace hlbvh::core
