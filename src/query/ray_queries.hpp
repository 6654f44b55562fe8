// One ray against a triangle mesh, closest hit or any hit: the input rules (NaN rays miss) and
// the triangle test plugged into the traversal. What the CPU batches and the CUDA kernels call.
#pragma once

#include <cstdint>

#include "core/vec3.hpp"
#include "hlbvh/config.hpp"
#include "hlbvh/query.hpp"
#include "query/mesh_triangles.hpp"
#include "query/ray_triangle.hpp"
#include "query/traverse_ray.hpp"

namespace hlbvh::query {

/// The NaN rule: a ray with a non-finite origin or direction, a zero direction, or a NaN bound
/// misses. Returns false for such a ray.
HLBVH_HD inline bool usable_ray(const Ray& r, TraceRay& out) {
  bool nonzero = false;
  for (int k = 0; k < 3; ++k) {
    if (!core::is_finite(r.origin[k]) || !core::is_finite(r.dir[k])) return false;
    nonzero = nonzero || r.dir[k] != 0.0f;
    out.org[k] = r.origin[k];
    out.dir[k] = r.dir[k];
  }
  if (!nonzero || r.t_min != r.t_min || r.t_max != r.t_max) return false;
  out.t_min = r.t_min;
  out.t_max = r.t_max;
  return true;
}

struct TriangleRayTest {
  pipeline::TriangleSource mesh;
  RaySpace space;
  std::uint32_t* bad;

  HLBVH_HD bool operator()(std::uint32_t prim, float t_lo, float t_hi, TriangleHit& h) const {
    const float *a, *b, *c;
    if (!triangle_vertices(mesh, prim, a, b, c)) {
      report_bad(bad, prim);
      return false;
    }
    return intersect_triangle(space, a, b, c, t_lo, t_hi, h);
  }
};

HLBVH_HD inline RayHit miss_hit() { return {inf_f(), kNone, 0.0f, 0.0f}; }

/// Closest hit of one ray; `nodes` non-empty.
HLBVH_HD inline TraceStatus closest_hit(const Node* nodes, const std::uint32_t* prim_order,
                                        const pipeline::TriangleSource& mesh, const Ray& ray, RayStackEntry* stack,
                                        std::uint32_t capacity, std::uint32_t* bad, RayHit& out, TraceCounters& count) {
  out = miss_hit();
  TraceRay r;
  if (!usable_ray(ray, r)) return TraceStatus::done;
  TriangleRayTest test{mesh, make_ray_space(r.org, r.dir), bad};
  ClosestHit best;
  const TraceStatus st = trace_closest(nodes, prim_order, r, stack, capacity, test, best, count);
  if (st == TraceStatus::done && best.prim != kNone) out = {best.t, best.prim, best.u, best.v};
  return st;
}

/// Any hit of one ray; `nodes` non-empty.
HLBVH_HD inline TraceStatus any_hit(const Node* nodes, const std::uint32_t* prim_order,
                                    const pipeline::TriangleSource& mesh, const Ray& ray, RayStackEntry* stack,
                                    std::uint32_t capacity, std::uint32_t* bad, bool& out, TraceCounters& count) {
  out = false;
  TraceRay r;
  if (!usable_ray(ray, r)) return TraceStatus::done;
  TriangleRayTest test{mesh, make_ray_space(r.org, r.dir), bad};
  return trace_any(nodes, prim_order, r, stack, capacity, test, out, count);
}

}  // namespace hlbvh::query
