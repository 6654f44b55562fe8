// Box-overlap traversal: every primitive of every leaf whose box overlaps the query box is offered
// to a callback, which decides. Closed intervals (touching overlaps); exact float compares, so a
// NaN query box overlaps nothing. Host and device.
#pragma once

#include <cstdint>

#include "hlbvh/config.hpp"
#include "hlbvh/node.hpp"
#include "query/traverse_ray.hpp"

namespace hlbvh::query {

HLBVH_HD inline bool boxes_overlap(const float* alo, const float* ahi, const float* blo, const float* bhi) {
  return alo[0] <= bhi[0] && blo[0] <= ahi[0] && alo[1] <= bhi[1] && blo[1] <= ahi[1] && alo[2] <= bhi[2] &&
         blo[2] <= ahi[2];
}

/// `visit(prim)` for each candidate primitive, in depth-first order.
template <class Visit>
HLBVH_HD TraceStatus trace_overlap(const Node* nodes, const std::uint32_t* prim_order, const float* lo, const float* hi,
                                   std::uint32_t* stack, std::uint32_t capacity, Visit& visit,
                                   TraceCounters& count_out) {
  TraceCounters count = count_out;
  TraceStatus status = TraceStatus::done;
  std::uint32_t sp = 0;
  std::uint32_t cur = 0;
  bool more = boxes_overlap(nodes[0].lo, nodes[0].hi, lo, hi);
  while (more) {
    ++count.nodes;
    const Node n = nodes[cur];
    if (is_leaf(n)) {
      const std::uint32_t end = leaf_first(n) + leaf_count(n);
      for (std::uint32_t s = leaf_first(n); s < end; ++s) {
        ++count.prims;
        visit(prim_order[s]);
      }
    } else {
      const Node& l = nodes[left_child(n)];
      const Node& r = nodes[right_child(n)];
      const bool hl = boxes_overlap(l.lo, l.hi, lo, hi), hr = boxes_overlap(r.lo, r.hi, lo, hi);
      if (hl && hr) {
        if (sp == capacity) {
          status = TraceStatus::overflow;
          break;
        }
        stack[sp++] = right_child(n);
        cur = left_child(n);
        continue;
      }
      if (hl || hr) {
        cur = hl ? left_child(n) : right_child(n);
        continue;
      }
    }
    more = sp > 0;
    if (more) cur = stack[--sp];
  }
  count_out = count;
  return status;
}

}  // namespace hlbvh::query
