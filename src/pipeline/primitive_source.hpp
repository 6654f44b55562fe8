// Where primitive boxes come from: triangles (indexed or soup) or user boxes. Host and device.
#pragma once

#include <cstdint>

#include "core/aabb.hpp"

namespace hlbvh::pipeline {

/// Triangles; `indices` null means a soup (triangle i = vertices 3i..3i+2).
struct TriangleSource {
  const float* vertices;
  std::uint32_t num_vertices;
  const std::uint32_t* indices;
  std::uint32_t count;

  /// False when an index is out of range; then `box` must not be called.
  HLBVH_HD bool indices_ok(std::uint32_t i) const {
    if (!indices) return true;
    return indices[3 * i] < num_vertices && indices[3 * i + 1] < num_vertices &&
           indices[3 * i + 2] < num_vertices;
  }
  HLBVH_HD core::Vec3 vertex(std::uint32_t v) const {
    return {vertices[3 * v], vertices[3 * v + 1], vertices[3 * v + 2]};
  }
  /// The box, and whether every coordinate is finite.
  HLBVH_HD bool box(std::uint32_t i, core::Aabb& out) const {
    const std::uint32_t a = indices ? indices[3 * i] : 3 * i;
    const std::uint32_t b = indices ? indices[3 * i + 1] : 3 * i + 1;
    const std::uint32_t c = indices ? indices[3 * i + 2] : 3 * i + 2;
    const core::Vec3 p = vertex(a), q = vertex(b), r = vertex(c);
    const bool finite = core::is_finite(p.x) && core::is_finite(p.y) && core::is_finite(p.z) &&
                        core::is_finite(q.x) && core::is_finite(q.y) && core::is_finite(q.z) &&
                        core::is_finite(r.x) && core::is_finite(r.y) && core::is_finite(r.z);
    out.lo = core::min3(p, core::min3(q, r));
    out.hi = core::max3(p, core::max3(q, r));
    return finite;
  }
};

/// Boxes given as lo/hi float triples; a box with NaN/Inf or lo > hi is invalid.
struct BoxSource {
  const float* lo;
  const float* hi;
  std::uint32_t count;

  HLBVH_HD bool indices_ok(std::uint32_t) const { return true; }
  HLBVH_HD bool box(std::uint32_t i, core::Aabb& out) const {
    out.lo = {lo[3 * i], lo[3 * i + 1], lo[3 * i + 2]};
    out.hi = {hi[3 * i], hi[3 * i + 1], hi[3 * i + 2]};
    const bool finite = core::is_finite(out.lo.x) && core::is_finite(out.lo.y) && core::is_finite(out.lo.z) &&
                        core::is_finite(out.hi.x) && core::is_finite(out.hi.y) && core::is_finite(out.hi.z);
    return finite && out.lo.x <= out.hi.x && out.lo.y <= out.hi.y && out.lo.z <= out.hi.z;
  }
};

}  // namespace hlbvh::pipeline
