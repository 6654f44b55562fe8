// One closest-point query against a triangle mesh: the input rule (a NaN point finds nothing)
// and the triangle test plugged into the nearest-first traversal. Host and device.
#pragma once

#include <cmath>
#include <cstdint>

#include "core/vec3.hpp"
#include "hlbvh/config.hpp"
#include "hlbvh/query.hpp"
#include "query/closest_point.hpp"
#include "query/mesh_triangles.hpp"
#include "query/ray_triangle.hpp"

namespace hlbvh::query {

struct TrianglePointTest {
  static constexpr double kRelativeSlack = 0.0;  // distances in double: the tolerance covers them
  pipeline::TriangleSource mesh;
  const float* p;
  std::uint32_t* bad;

  HLBVH_HD bool operator()(std::uint32_t prim, PointOnTriangle& q) const {
    const float *a, *b, *c;
    if (!triangle_vertices(mesh, prim, a, b, c)) {
      report_bad(bad, prim);
      return false;
    }
    q = closest_point_on_triangle(p, a, b, c);
    return true;
  }
};

HLBVH_HD inline ClosestPoint no_point() {
  const float nan = nan_f();
  return {inf_f(), kNone, {nan, nan, nan}, 0.0f, 0.0f};
}

/// The float result of a candidate found for query point p on triangle (a, b, c). The point
/// comes from the vertices and the barycentrics, not from p plus the offset: far from the mesh
/// (p at 1e17 against a unit triangle) that sum cancels to a point off the triangle.
HLBVH_HD inline ClosestPoint to_closest_point(const NearestHit& h, const float* a, const float* b, const float* c) {
  ClosestPoint out;
  out.distance = float(sqrt(h.d2));
  out.prim = h.prim;
  for (int k = 0; k < 3; ++k)
    out.point[k] = float(double(a[k]) + h.where.u * (double(b[k]) - a[k]) + h.where.v * (double(c[k]) - a[k]));
  out.u = float(h.where.u);
  out.v = float(h.where.v);
  return out;
}

HLBVH_HD inline bool usable_point(const float* p) {
  return core::is_finite(p[0]) && core::is_finite(p[1]) && core::is_finite(p[2]);
}

/// The squared search bound for max_distance: the square of the next float up, so that every
/// candidate whose float distance can round to <= max_distance is inside it.
HLBVH_HD inline double search_bound_d2(float max_distance) {
  const double up = max_distance < inf_f() ? double(nextafterf(max_distance, inf_f())) : double(inf_f());
  return up * up;
}

/// Closest point of one query; `nodes` non-empty, max_distance >= 0 (may be +inf). The answer is
/// the nearest candidate if its float distance is <= max_distance, else none.
HLBVH_HD inline TraceStatus closest_point(const Node* nodes, const std::uint32_t* prim_order,
                                          const pipeline::TriangleSource& mesh, const float* p, float max_distance,
                                          PointStackEntry* stack, std::uint32_t capacity, std::uint32_t* bad,
                                          ClosestPoint& out, TraceCounters& count) {
  out = no_point();
  if (!usable_point(p)) return TraceStatus::done;
  TrianglePointTest test{mesh, p, bad};
  NearestHit best;
  const TraceStatus st =
      trace_nearest(nodes, prim_order, p, search_bound_d2(max_distance), stack, capacity, test, best, count);
  const float *a, *b, *c;
  if (st == TraceStatus::done && best.prim != kNone && triangle_vertices(mesh, best.prim, a, b, c)) {
    const ClosestPoint hit = to_closest_point(best, a, b, c);
    if (hit.distance <= max_distance) out = hit;
  }
  return st;
}

}  // namespace hlbvh::query
