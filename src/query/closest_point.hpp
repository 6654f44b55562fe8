// Closest points: the exact point-triangle closest point and the nearest-first traversal.
// Host and device.
//
// Point-triangle: the Voronoi-region method described by C. Ericson, "Real-Time Collision
// Detection" (2005), section 5.1.5: the signs of a few dot products tell whether the closest
// point is a vertex, a point of an edge, or inside the face, tested in that order. Everything
// is in double and relative to the query point, so rounding is tiny next to the distances
// compared (products of floats are exact in double). Zero-area triangles, whose face case would
// divide by zero, take the closest point of their three edges.
//
// Traversal: children in order of box distance; a box is pruned when its squared distance
// exceeds the best squared distance by more than a tolerance that covers the rounding of the
// triangle test (1e-12 of the squared size of the problem) and, for distances that a test
// reports in float (a user's callback), a relative slack of a few float ulps (the test's
// kRelativeSlack), so pruning never changes the answer: smallest squared distance, then smallest
// primitive index.
#pragma once

#include <cstdint>

#include "hlbvh/config.hpp"
#include "hlbvh/node.hpp"
#include "query/traverse_ray.hpp"

namespace hlbvh::query {

struct DVec {
  double x, y, z;
};

HLBVH_HD inline DVec dsub(const DVec& a, const DVec& b) { return {a.x - b.x, a.y - b.y, a.z - b.z}; }
HLBVH_HD inline DVec dadd(const DVec& a, const DVec& b) { return {a.x + b.x, a.y + b.y, a.z + b.z}; }
HLBVH_HD inline DVec dscale(const DVec& a, double s) { return {a.x * s, a.y * s, a.z * s}; }
HLBVH_HD inline double ddot(const DVec& a, const DVec& b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
HLBVH_HD inline DVec drel(const float* v, const float* p) {
  return {double(v[0]) - p[0], double(v[1]) - p[1], double(v[2]) - p[2]};
}
HLBVH_HD inline double dabs(double x) { return x < 0.0 ? -x : x; }
/// num / den for num, den >= 0 with 0 / 0 taken as 0 (an edge of zero length).
HLBVH_HD inline double ratio(double num, double den) { return den > 0.0 ? num / den : 0.0; }

/// A closest point relative to the query point, with barycentrics of the second and third vertex.
struct PointOnTriangle {
  DVec offset;  // closest point minus query point
  double d2;    // |offset|^2
  double u, v;
};

/// Closest point of segment a + s (b - a), s in [0, 1], to the origin.
HLBVH_HD inline void closest_on_segment(const DVec& a, const DVec& b, double& s, DVec& q) {
  const DVec ab = dsub(b, a);
  const double len2 = ddot(ab, ab);
  s = 0.0;
  if (len2 > 0.0) {
    s = -ddot(a, ab) / len2;
    s = s < 0.0 ? 0.0 : (s > 1.0 ? 1.0 : s);
  }
  q = dadd(a, dscale(ab, s));
}

/// Zero-area fallback: the best of the three edges (first edge on ties).
HLBVH_HD inline PointOnTriangle closest_on_edges(const DVec& a, const DVec& b, const DVec& c) {
  double s;
  DVec q;
  closest_on_segment(a, b, s, q);
  PointOnTriangle best{q, ddot(q, q), s, 0.0};
  closest_on_segment(a, c, s, q);
  if (ddot(q, q) < best.d2) best = {q, ddot(q, q), 0.0, s};
  closest_on_segment(b, c, s, q);
  if (ddot(q, q) < best.d2) best = {q, ddot(q, q), 1.0 - s, s};
  return best;
}

HLBVH_HD inline PointOnTriangle on_triangle(const DVec& q, double u, double v) {
  return PointOnTriangle{q, ddot(q, q), u, v};
}

/// The closest point of triangle (va, vb, vc) to p.
HLBVH_HD inline PointOnTriangle closest_point_on_triangle(const float* p, const float* va, const float* vb,
                                                          const float* vc) {
  // Vertices relative to p: the query point is the origin, so "p - x" is "-x".
  const DVec a = drel(va, p), b = drel(vb, p), c = drel(vc, p);
  const DVec ab = dsub(b, a), ac = dsub(c, a);
  const DVec ap = dscale(a, -1.0), bp = dscale(b, -1.0), cp = dscale(c, -1.0);
  // A triangle of zero area (two vertices equal, or all three on a line) has no face region, and
  // the region tests below divide by zero on it: take the best of its edges instead.
  const double nx = ab.x * ac.y - ab.y * ac.x, ny = ab.y * ac.z - ab.z * ac.y, nz = ab.z * ac.x - ab.x * ac.z;
  if (!(nx * nx + ny * ny + nz * nz > 0.0)) return closest_on_edges(a, b, c);

  const double d1 = ddot(ab, ap), d2 = ddot(ac, ap);
  if (d1 <= 0.0 && d2 <= 0.0) return on_triangle(a, 0.0, 0.0);  // vertex region of a
  const double d3 = ddot(ab, bp), d4 = ddot(ac, bp);
  if (d3 >= 0.0 && d4 <= d3) return on_triangle(b, 1.0, 0.0);  // vertex region of b
  const double vc_ = d1 * d4 - d3 * d2;
  if (vc_ <= 0.0 && d1 >= 0.0 && d3 <= 0.0) {  // edge ab
    const double s = ratio(d1, d1 - d3);
    return on_triangle(dadd(a, dscale(ab, s)), s, 0.0);
  }
  const double d5 = ddot(ab, cp), d6 = ddot(ac, cp);
  if (d6 >= 0.0 && d5 <= d6) return on_triangle(c, 0.0, 1.0);  // vertex region of c
  const double vb_ = d5 * d2 - d1 * d6;
  if (vb_ <= 0.0 && d2 >= 0.0 && d6 <= 0.0) {  // edge ac
    const double s = ratio(d2, d2 - d6);
    return on_triangle(dadd(a, dscale(ac, s)), 0.0, s);
  }
  const double va_ = d3 * d6 - d5 * d4;
  if (va_ <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0) {  // edge bc
    const double s = ratio(d4 - d3, (d4 - d3) + (d5 - d6));
    return on_triangle(dadd(b, dscale(dsub(c, b), s)), 1.0 - s, s);
  }
  const double sum = va_ + vb_ + vc_;
  if (!(sum > 0.0 && sum - sum == 0.0)) return closest_on_edges(a, b, c);  // zero area (or overflow)
  const double v = vb_ / sum, w = vc_ / sum;                               // inside the face
  return on_triangle(dadd(a, dadd(dscale(ab, v), dscale(ac, w))), v, w);
}

/// Squared distance from p to the box (0 inside).
HLBVH_HD inline double box_distance2(const float* p, const Node& n) {
  double s = 0.0;
  for (int k = 0; k < 3; ++k) {
    const double lo = double(n.lo[k]) - p[k], hi = double(p[k]) - n.hi[k];
    const double d = lo > 0.0 ? lo : (hi > 0.0 ? hi : 0.0);
    s += d * d;
  }
  return s;
}

/// The prune tolerance of one query: 1e-12 of the squared largest |corner - p| of the root box.
HLBVH_HD inline double prune_tolerance(const float* p, const Node& root) {
  double m = 0.0;
  for (int k = 0; k < 3; ++k) {
    const double a = double(root.lo[k]) - p[k], b = double(root.hi[k]) - p[k];
    m = dabs(a) > m ? dabs(a) : m;
    m = dabs(b) > m ? dabs(b) : m;
  }
  return 1e-12 * 3.0 * m * m;
}

struct PointStackEntry {
  std::uint32_t node;
  double d2;
};

/// The best candidate so far; prim == kNone for none. `point` and the barycentrics are what the
/// primitive test reported.
struct NearestHit {
  double d2;
  std::uint32_t prim;
  PointOnTriangle where;
};

/// Nearest primitive to p with squared distance <= max_d2. `test(prim, PointOnTriangle&)` fills
/// the candidate (d2 at least) and returns false when the primitive cannot be used;
/// `Test::kRelativeSlack` is how far below its box's distance, relatively, a candidate's
/// reported squared distance may lie.
template <class Test>
HLBVH_HD TraceStatus trace_nearest(const Node* nodes, const std::uint32_t* prim_order, const float* p, double max_d2,
                                   PointStackEntry* stack, std::uint32_t capacity, Test& test, NearestHit& best_out,
                                   TraceCounters& count_out) {
  // Locals, written back once: stores through the references could alias the node fields.
  NearestHit best;
  best.d2 = max_d2;
  best.prim = kNone;
  TraceCounters count = count_out;
  TraceStatus status = TraceStatus::done;
  const double tol = prune_tolerance(p, nodes[0]);
  constexpr double slack = 1.0 + Test::kRelativeSlack;  // 1 for exact tests: folded away
  std::uint32_t sp = 0;
  std::uint32_t cur = 0;
  bool more = box_distance2(p, nodes[0]) <= max_d2 + tol;
  while (more) {
    ++count.nodes;
    const Node n = nodes[cur];
    if (is_leaf(n)) {
      const std::uint32_t end = leaf_first(n) + leaf_count(n);
      for (std::uint32_t s = leaf_first(n); s < end; ++s) {
        const std::uint32_t prim = prim_order[s];
        PointOnTriangle q;
        ++count.prims;
        if (test(prim, q) && (q.d2 < best.d2 || (q.d2 == best.d2 && prim < best.prim))) best = {q.d2, prim, q};
      }
    } else {
      const double dl = box_distance2(p, nodes[left_child(n)]);
      const double dr = box_distance2(p, nodes[right_child(n)]);
      const double reach = best.d2 * slack + tol;
      const bool hl = dl <= reach, hr = dr <= reach;
      if (hl && hr) {
        if (sp == capacity) {
          status = TraceStatus::overflow;
          break;
        }
        const bool left_first = dl <= dr;
        stack[sp++] = {left_first ? right_child(n) : left_child(n), left_first ? dr : dl};
        cur = left_first ? left_child(n) : right_child(n);
        continue;
      }
      if (hl || hr) {
        cur = hl ? left_child(n) : right_child(n);
        continue;
      }
    }
    more = false;
    while (sp > 0) {
      const PointStackEntry e = stack[--sp];
      if (e.d2 <= best.d2 * slack + tol) {
        cur = e.node;
        more = true;
        break;
      }
    }
  }
  best_out = best;
  count_out = count;
  return status;
}

}  // namespace hlbvh::query
