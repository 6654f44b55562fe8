// Closest-hit and any-hit ray traversal of the hlbvh::Node layout, templated on the primitive
// test so that triangle meshes and user callbacks (box-only trees) share it. Host and device.
//
// Near child first: at an inner node both child boxes are tested, the nearer is entered and the
// farther pushed with its entry t, which is re-checked against the best hit when popped. The
// stack holds at most one entry per level of the current path, so a stack of `capacity` entries
// serves any tree of depth <= capacity; a deeper path returns TraceStatus::overflow and the
// caller reruns the ray with a larger stack (traversal state is not kept).
//
// The tie rule (smallest t, then smallest primitive index) holds exactly because a box is
// skipped only when its conservative entry t is strictly beyond the best hit, so a box that may
// hold an equal t is still opened.
#pragma once

#include <cstdint>

#include "hlbvh/config.hpp"
#include "hlbvh/node.hpp"
#include "query/ray_box.hpp"

namespace hlbvh::query {

/// Paths of up to this many levels fit the fixed stack of the batched queries.
inline constexpr std::uint32_t kStackCapacity = 128;

enum class TraceStatus : std::uint8_t { done, overflow };

struct RayStackEntry {
  std::uint32_t node;
  float t;
};

/// The best hit so far; prim == kNone for none.
struct ClosestHit {
  float t;
  std::uint32_t prim;
  float u, v;
};

struct TraceCounters {
  std::uint32_t nodes = 0;
  std::uint32_t prims = 0;
};

/// The ray as the traversal sees it; `dir` finite and non-zero, t_min <= t_max not required.
struct TraceRay {
  float org[3];
  float dir[3];
  float t_min, t_max;
};

/// Closest hit. `test(prim, t_lo, t_hi, TriangleHit&)` reports a hit with t in [t_lo, t_hi].
template <class Test>
HLBVH_HD TraceStatus trace_closest(const Node* nodes, const std::uint32_t* prim_order, const TraceRay& ray,
                                   RayStackEntry* stack, std::uint32_t capacity, Test& test, ClosestHit& best_out,
                                   TraceCounters& count_out) {
  // Locals, written back once: stores through the references could alias the node fields.
  ClosestHit best = {ray.t_max, kNone, 0.0f, 0.0f};
  TraceCounters count = count_out;
  TraceStatus status = TraceStatus::done;
  const BoxRay br = make_box_ray(ray.org, ray.dir, nodes[0]);
  float t_enter;
  std::uint32_t sp = 0;
  std::uint32_t cur = 0;
  bool more = enter_box(br, nodes[0], ray.t_min, ray.t_max, t_enter);
  while (more) {
    ++count.nodes;
    const Node n = nodes[cur];
    if (is_leaf(n)) {
      const std::uint32_t end = leaf_first(n) + leaf_count(n);
      for (std::uint32_t s = leaf_first(n); s < end; ++s) {
        const std::uint32_t prim = prim_order[s];
        TriangleHit h;
        ++count.prims;
        if (test(prim, ray.t_min, best.t, h) && (h.t < best.t || prim < best.prim)) best = {h.t, prim, h.u, h.v};
      }
    } else {
      float tl, tr;
      const bool hl = enter_box(br, nodes[left_child(n)], ray.t_min, best.t, tl);
      const bool hr = enter_box(br, nodes[right_child(n)], ray.t_min, best.t, tr);
      if (hl && hr) {
        if (sp == capacity) {
          status = TraceStatus::overflow;
          break;
        }
        const bool left_first = tl <= tr;  // ties: left first, a fixed order
        stack[sp++] = {left_first ? right_child(n) : left_child(n), left_first ? tr : tl};
        cur = left_first ? left_child(n) : right_child(n);
        continue;
      }
      if (hl || hr) {
        cur = hl ? left_child(n) : right_child(n);
        continue;
      }
    }
    // Pop the next box that may still hold a hit no worse than the best.
    more = false;
    while (sp > 0) {
      const RayStackEntry e = stack[--sp];
      if (e.t <= best.t) {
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

/// Any hit in [t_min, t_max]: stops at the first primitive that reports one.
template <class Test>
HLBVH_HD TraceStatus trace_any(const Node* nodes, const std::uint32_t* prim_order, const TraceRay& ray,
                               RayStackEntry* stack, std::uint32_t capacity, Test& test, bool& hit_out,
                               TraceCounters& count_out) {
  TraceCounters count = count_out;
  TraceStatus status = TraceStatus::done;
  bool hit = false;
  const BoxRay br = make_box_ray(ray.org, ray.dir, nodes[0]);
  float t_enter;
  std::uint32_t sp = 0;
  std::uint32_t cur = 0;
  bool more = enter_box(br, nodes[0], ray.t_min, ray.t_max, t_enter);
  while (more && !hit) {
    ++count.nodes;
    const Node n = nodes[cur];
    if (is_leaf(n)) {
      const std::uint32_t end = leaf_first(n) + leaf_count(n);
      for (std::uint32_t s = leaf_first(n); s < end && !hit; ++s) {
        TriangleHit h;
        ++count.prims;
        hit = test(prim_order[s], ray.t_min, ray.t_max, h);
      }
    } else {
      float tl, tr;
      const bool hl = enter_box(br, nodes[left_child(n)], ray.t_min, ray.t_max, tl);
      const bool hr = enter_box(br, nodes[right_child(n)], ray.t_min, ray.t_max, tr);
      if (hl && hr) {
        if (sp == capacity) {
          status = TraceStatus::overflow;
          break;
        }
        const bool left_first = tl <= tr;
        stack[sp++] = {left_first ? right_child(n) : left_child(n), 0.0f};
        cur = left_first ? left_child(n) : right_child(n);
        continue;
      }
      if (hl || hr) {
        cur = hl ? left_child(n) : right_child(n);
        continue;
      }
    }
    more = sp > 0;
    if (more) cur = stack[--sp].node;
  }
  hit_out = hit;
  count_out = count;
  return status;
}

}  // namespace hlbvh::query
