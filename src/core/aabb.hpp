// Axis-aligned boxes: union, area and the scaling that keeps areas finite for any finite scene.
#pragma once

#include <cfloat>

#include "core/vec3.hpp"

namespace hlbvh::core {

struct Aabb {
  Vec3 lo, hi;
};

/// The empty box: the identity of `merge`.
HLBVH_HD inline Aabb empty_box() { return {{FLT_MAX, FLT_MAX, FLT_MAX}, {-FLT_MAX, -FLT_MAX, -FLT_MAX}}; }

HLBVH_HD inline Aabb merge(const Aabb& a, const Aabb& b) { return {min3(a.lo, b.lo), max3(a.hi, b.hi)}; }
HLBVH_HD inline Aabb merge(const Aabb& a, const Vec3& p) { return {min3(a.lo, p), max3(a.hi, p)}; }

HLBVH_HD inline bool is_empty(const Aabb& a) { return a.hi.x < a.lo.x; }

HLBVH_HD inline Vec3 centroid(const Aabb& a) { return midpoint(a.lo, a.hi); }

/// Areas in the units of a scene: extents are multiplied by `inv_scale` (one over the scene's
/// largest half extent) so that areas of any box inside the scene lie in [0, 12] and neither
/// overflow for huge coordinates nor underflow for tiny ones. One scalar keeps area ratios exact.
struct AreaScale {
  float inv_scale;
};

HLBVH_HD inline AreaScale make_area_scale(const Aabb& scene) {
  const Vec3 h = half_extent(scene.lo, scene.hi);
  const float m = max_f(h.x, max_f(h.y, h.z));
  float inv = m > 0.0f ? 1.0f / m : 1.0f;
  if (!(inv <= 1e30f)) inv = 1e30f;  // a subnormal extent: keep the scale finite
  return {inv};
}

/// Half the surface area of the box, in scene units (0 for an empty box).
HLBVH_HD inline float half_area(const Aabb& a, AreaScale s) {
  if (is_empty(a)) return 0.0f;
  const Vec3 h = half_extent(a.lo, a.hi);
  const float x = h.x * s.inv_scale, y = h.y * s.inv_scale, z = h.z * s.inv_scale;
  return x * y + y * z + z * x;
}

}  // namespace hlbvh::core
