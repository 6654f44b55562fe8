// The ray oracle: closest hits by brute force and through a BVH, with the same double-precision
// triangle test on both sides so the answers are comparable bit for bit. Header-only.
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include "hlbvh/bvh.hpp"
#include "support/scenes.hpp"

namespace hlbvh::test {

using DVec3 = std::array<double, 3>;

struct Ray {
  DVec3 origin{};
  DVec3 dir{};
  double tmax = std::numeric_limits<double>::infinity();
};

/// The closest hit: smallest t, then smallest primitive index. prim is kNoHit for a miss.
struct Hit {
  static constexpr std::uint32_t kNoHit = 0xffffffffu;
  double t = std::numeric_limits<double>::infinity();
  std::uint32_t prim = kNoHit;

  [[nodiscard]] bool hit() const { return prim != kNoHit; }
  bool operator==(const Hit&) const = default;

  // Keeps the hit (t, p) when it is closer, in the tie order above.
  void offer(double t_new, std::uint32_t p) {
    if (t_new < t || (t_new == t && p < prim)) {
      t = t_new;
      prim = p;
    }
  }
};

namespace detail {
inline DVec3 sub(const float* a, const float* b) { return {double(a[0]) - b[0], double(a[1]) - b[1], double(a[2]) - b[2]}; }
inline DVec3 cross(const DVec3& a, const DVec3& b) {
  return {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
}
inline double dot(const DVec3& a, const DVec3& b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
}  // namespace detail

/// Möller–Trumbore in double. Returns t in [0, ray.tmax], or NaN for a miss (degenerate
/// triangles, det == 0, never hit). No epsilon, so it works at any scale.
inline double intersect_triangle(const Ray& ray, const float* v0, const float* v1, const float* v2) {
  using namespace detail;
  constexpr double kMiss = std::numeric_limits<double>::quiet_NaN();
  const DVec3 e1 = sub(v1, v0);
  const DVec3 e2 = sub(v2, v0);
  const DVec3 p = cross(ray.dir, e2);
  const double det = dot(e1, p);
  if (det == 0.0 || !std::isfinite(det)) return kMiss;
  const double inv = 1.0 / det;
  const DVec3 s = {ray.origin[0] - v0[0], ray.origin[1] - v0[1], ray.origin[2] - v0[2]};
  const double u = dot(s, p) * inv;
  if (!(u >= 0.0 && u <= 1.0)) return kMiss;
  const DVec3 q = cross(s, e1);
  const double v = dot(ray.dir, q) * inv;
  if (!(v >= 0.0 && u + v <= 1.0)) return kMiss;
  const double t = dot(e2, q) * inv;
  return t >= 0.0 && t <= ray.tmax ? t : kMiss;
}

inline double intersect_triangle(const Ray& ray, const Scene& scene, std::size_t t) {
  return intersect_triangle(ray, scene.vertex(t, 0), scene.vertex(t, 1), scene.vertex(t, 2));
}

/// Every valid triangle tried; invalid ones are not in a BVH, so they are skipped here too.
inline Hit brute_force_closest_hit(const Scene& scene, const Ray& ray) {
  Hit best;
  for (std::size_t t = 0; t < scene.triangle_count(); ++t) {
    if (!scene.valid(t)) continue;
    const double th = intersect_triangle(ray, scene, t);
    if (!std::isnan(th)) best.offer(th, static_cast<std::uint32_t>(t));
  }
  return best;
}

/// Slab test against the box grown by 1e-6 of its largest coordinate magnitude, so rounding can
/// never reject a box holding a hit. A zero direction component (where 1/d is inf and 0 * inf
/// is NaN) is handled apart: the slab holds the whole ray when the origin is inside it.
/// Returns the entry t (<= every hit inside), or NaN when the ray misses [0, tmax].
inline double enter_box(const Ray& ray, const Node& node) {
  double mag = 0.0;
  for (int k = 0; k < 3; ++k) mag = std::max({mag, std::abs(double(node.lo[k])), std::abs(double(node.hi[k]))});
  const double pad = mag * 1e-6;
  double tnear = 0.0;
  double tfar = ray.tmax;
  for (int k = 0; k < 3; ++k) {
    const double lo = node.lo[k] - pad;
    const double hi = node.hi[k] + pad;
    const double o = ray.origin[k];
    const double d = ray.dir[k];
    if (d == 0.0) {
      if (o < lo || o > hi) return std::numeric_limits<double>::quiet_NaN();
      continue;
    }
    double t0 = (lo - o) / d;
    double t1 = (hi - o) / d;
    if (t0 > t1) std::swap(t0, t1);
    tnear = std::max(tnear, t0);
    tfar = std::min(tfar, t1);
  }
  return tnear <= tfar ? tnear : std::numeric_limits<double>::quiet_NaN();
}

/// Stack traversal of the hlbvh::Node layout. A box is skipped only when its (conservative)
/// entry lies beyond the best hit so far, so ties in t are still found.
inline Hit bvh_closest_hit(const Bvh& bvh, const Scene& scene, const Ray& ray) {
  Hit best;
  if (bvh.nodes.empty()) return best;
  std::vector<std::uint32_t> stack{0};
  while (!stack.empty()) {
    const Node& node = bvh.nodes[stack.back()];
    stack.pop_back();
    const double t_enter = enter_box(ray, node);
    if (std::isnan(t_enter) || t_enter > best.t) continue;
    if (is_leaf(node)) {
      for (std::uint32_t s = leaf_first(node); s < leaf_first(node) + leaf_count(node); ++s) {
        const std::uint32_t prim = bvh.prim_order[s];
        const double th = intersect_triangle(ray, scene, prim);
        if (!std::isnan(th)) best.offer(th, prim);
      }
    } else {
      stack.push_back(right_child(node));
      stack.push_back(left_child(node));
    }
  }
  return best;
}

/// Rays around the scene: origins in the scene's box doubled; directions random, axis-parallel,
/// with one zero component, or aimed at a random point of a random valid triangle (so many hit),
/// from a random origin or axis-parallel.
inline std::vector<Ray> random_rays(const Scene& scene, int count, std::uint32_t seed) {
  std::mt19937 gen(seed);
  const auto uni = [&](double a, double b) { return std::uniform_real_distribution<double>(a, b)(gen); };
  std::vector<std::size_t> valid;
  DVec3 lo{1, 1, 1}, hi{-1, -1, -1};
  for (std::size_t t = 0; t < scene.triangle_count(); ++t) {
    if (!scene.valid(t)) continue;
    if (valid.empty()) lo = hi = {scene.vertex(t, 0)[0], scene.vertex(t, 0)[1], scene.vertex(t, 0)[2]};
    valid.push_back(t);
    for (int j = 0; j < 3; ++j) {
      for (int k = 0; k < 3; ++k) {
        lo[k] = std::min(lo[k], double(scene.vertex(t, j)[k]));
        hi[k] = std::max(hi[k], double(scene.vertex(t, j)[k]));
      }
    }
  }
  if (valid.empty()) lo = {-1, -1, -1}, hi = {1, 1, 1};
  DVec3 c;
  double extent = 0.0, mag = 0.0;
  for (int k = 0; k < 3; ++k) {
    c[k] = 0.5 * (lo[k] + hi[k]);
    extent = std::max(extent, hi[k] - lo[k]);
    mag = std::max(mag, std::abs(c[k]));
  }
  if (extent == 0.0) extent = mag > 0.0 ? mag * 1e-3 : 1.0;  // all at one point

  std::vector<Ray> rays;
  for (int i = 0; i < count; ++i) {
    Ray r;
    for (int k = 0; k < 3; ++k) r.origin[k] = c[k] + uni(-extent, extent);
    const int kind = i % 5;
    if ((kind == 3 || kind == 4) && !valid.empty()) {
      // Aim at a random interior point of a random valid triangle.
      const std::size_t t = valid[std::uniform_int_distribution<std::size_t>(0, valid.size() - 1)(gen)];
      double a = uni(0, 1), b = uni(0, 1);
      if (a + b > 1) a = 1 - a, b = 1 - b;
      DVec3 target;
      for (int k = 0; k < 3; ++k) {
        const double v0 = scene.vertex(t, 0)[k], v1 = scene.vertex(t, 1)[k], v2 = scene.vertex(t, 2)[k];
        target[k] = v0 + a * (v1 - v0) + b * (v2 - v0);
        r.dir[k] = target[k] - r.origin[k];
      }
      if (kind == 4) {  // axis-parallel through the target: zero components with a hit
        const int axis = i % 3;
        const double sign = uni(0, 1) < 0.5 ? -1.0 : 1.0;
        r.origin = target;
        r.origin[axis] -= sign * 2 * extent;
        r.dir = {0, 0, 0};
        r.dir[axis] = sign;
      }
    } else {
      for (double& d : r.dir) d = uni(-1, 1);
      if (kind == 1) {  // axis-parallel
        const int axis = i % 3;
        r.dir = {0, 0, 0};
        r.dir[axis] = uni(0, 1) < 0.5 ? -1.0 : 1.0;
      } else if (kind == 2) {  // parallel to one coordinate plane
        r.dir[i % 3] = 0.0;
      }
    }
    if (r.dir == DVec3{0, 0, 0}) r.dir = {1, 0, 0};
    rays.push_back(r);
  }
  return rays;
}

/// Counts of a comparison of BVH traversal with brute force.
struct RayComparison {
  std::size_t rays = 0, hits = 0, mismatches = 0;
  std::string first_mismatch;
};

/// Casts `count` random rays at the scene both ways; every ray must give the same primitive and t.
inline void compare_closest_hits(const Bvh& bvh, const Scene& scene, int count, std::uint32_t seed,
                                 RayComparison& out) {
  for (const Ray& ray : random_rays(scene, count, seed)) {
    const Hit expected = brute_force_closest_hit(scene, ray);
    const Hit got = bvh_closest_hit(bvh, scene, ray);
    if ((got.prim != expected.prim || got.t != expected.t) && out.mismatches++ == 0)
      out.first_mismatch = scene.name + ": ray " + std::to_string(out.rays) + " expected prim " +
                           std::to_string(expected.prim) + " got " + std::to_string(got.prim);
    ++out.rays;
    out.hits += expected.hit() ? 1 : 0;
  }
}

}  // namespace hlbvh::test
