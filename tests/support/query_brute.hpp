// Brute-force answers of the queries, with THE SAME primitive tests the library's traversals use
// (src/query), so that tree and loop must agree bit for bit, ties included. Header-only.
#pragma once

#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <random>
#include <vector>

#include "hlbvh/query.hpp"
#include "query/closest_point.hpp"
#include "query/point_queries.hpp"
#include "query/ray_queries.hpp"
#include "query/ray_triangle.hpp"
#include "support/rays.hpp"
#include "support/scenes.hpp"

namespace hlbvh::test {

/// Closest hit over every valid triangle: smallest t, then smallest index.
inline RayHit brute_hit(const Scene& scene, const hlbvh::Ray& ray) {
  RayHit best{std::numeric_limits<float>::infinity(), kNoPrim, 0.0f, 0.0f};
  query::TraceRay r;
  if (!query::usable_ray(ray, r)) return best;
  const query::RaySpace s = query::make_ray_space(r.org, r.dir);
  float limit = r.t_max;
  for (std::size_t t = 0; t < scene.triangle_count(); ++t) {
    if (!scene.valid(t)) continue;
    query::TriangleHit h;
    if (!query::intersect_triangle(s, scene.vertex(t, 0), scene.vertex(t, 1), scene.vertex(t, 2), r.t_min, limit, h))
      continue;
    if (h.t < best.t || (h.t == best.t && t < best.prim)) {
      best = {h.t, static_cast<std::uint32_t>(t), h.u, h.v};
      limit = h.t;
    }
  }
  return best;
}

/// Closest point over every valid triangle: smallest squared distance (in double), then smallest
/// index; none when its float distance exceeds max_distance.
inline ClosestPoint brute_closest(const Scene& scene, const float* p, float max_distance) {
  ClosestPoint none{std::numeric_limits<float>::infinity(), kNoPrim, {NAN, NAN, NAN}, 0.0f, 0.0f};
  if (!query::usable_point(p)) return none;
  query::NearestHit best{std::numeric_limits<double>::infinity(), kNoPrim, {}};
  for (std::size_t t = 0; t < scene.triangle_count(); ++t) {
    if (!scene.valid(t)) continue;
    const query::PointOnTriangle q =
        query::closest_point_on_triangle(p, scene.vertex(t, 0), scene.vertex(t, 1), scene.vertex(t, 2));
    if (q.d2 < best.d2 || (q.d2 == best.d2 && t < best.prim)) best = {q.d2, static_cast<std::uint32_t>(t), q};
  }
  if (best.prim == kNoPrim) return none;
  const ClosestPoint c =
      query::to_closest_point(best, scene.vertex(best.prim, 0), scene.vertex(best.prim, 1), scene.vertex(best.prim, 2));
  return c.distance <= max_distance ? c : none;
}

/// Float rays from the double oracle's generator, plus NaN rays and clipped intervals.
inline std::vector<hlbvh::Ray> query_rays(const Scene& scene, int count, std::uint32_t seed) {
  std::vector<hlbvh::Ray> rays;
  for (const test::Ray& d : random_rays(scene, count, seed)) {
    hlbvh::Ray r;
    for (int k = 0; k < 3; ++k) {
      r.origin[k] = float(d.origin[k]);
      r.dir[k] = float(d.dir[k]);
    }
    rays.push_back(r);
  }
  std::mt19937 gen(seed ^ 0x5bd1e995u);
  const float nan = std::numeric_limits<float>::quiet_NaN();
  for (std::size_t i = 0; i < rays.size(); ++i) {
    hlbvh::Ray& r = rays[i];
    switch (gen() % 16) {
      case 0:
        r.origin[gen() % 3] = nan;
        break;
      case 1:
        r.dir[gen() % 3] = nan;
        break;
      case 2:
        r.t_min = nan;
        break;
      case 3:
        r.dir[0] = r.dir[1] = r.dir[2] = 0.0f;
        break;
      case 4:
        r.t_max = std::uniform_real_distribution<float>(0.0f, 2.0f)(gen);
        break;
      case 5:
        r.t_min = std::uniform_real_distribution<float>(0.0f, 1.0f)(gen);
        break;
      case 6:
        r.dir[gen() % 3] = -0.0f;
        break;  // a signed zero component
      default:
        break;
    }
  }
  return rays;
}

/// Bitwise equality of floats, NaN equal to NaN.
inline bool same_float(float a, float b) { return std::memcmp(&a, &b, sizeof a) == 0 || (a != a && b != b); }

}  // namespace hlbvh::test
