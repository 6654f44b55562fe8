// The two steps of a refit, one node each: a leaf's box from its primitives, an inner node's box
// from its children. The CPU (reverse preorder per subtree) and the CUDA backend (bottom-up with
// arrival counters) schedule them differently; the boxes come out the same. Host and device.
#pragma once

#include <cstdint>

#include "core/aabb.hpp"
#include "hlbvh/config.hpp"
#include "hlbvh/node.hpp"
#include "query/mesh_triangles.hpp"

namespace hlbvh::query {

HLBVH_HD inline void store_box(Node& n, const core::Aabb& b) {
  n.lo[0] = b.lo.x;
  n.lo[1] = b.lo.y;
  n.lo[2] = b.lo.z;
  n.hi[0] = b.hi.x;
  n.hi[1] = b.hi.y;
  n.hi[2] = b.hi.z;
}

HLBVH_HD inline core::Aabb load_box(const Node& n) {
  return {{n.lo[0], n.lo[1], n.lo[2]}, {n.hi[0], n.hi[1], n.hi[2]}};
}

/// Recomputes leaf `n` from its primitives (the build's rule: min/max, -0 as +0). Returns the
/// first primitive that cannot be boxed (out of range, bad index, NaN/Inf, inverted), or kNone.
template <class Src>
HLBVH_HD std::uint32_t refit_leaf(Node& n, const std::uint32_t* prim_order, const Src& src) {
  core::Aabb box = core::empty_box();
  const std::uint32_t end = leaf_first(n) + leaf_count(n);
  for (std::uint32_t s = leaf_first(n); s < end; ++s) {
    const std::uint32_t prim = prim_order[s];
    core::Aabb b;
    if (prim >= src.count || !src.indices_ok(prim) || !src.box(prim, b)) return prim;
    b.lo = {core::canonical_zero(b.lo.x), core::canonical_zero(b.lo.y), core::canonical_zero(b.lo.z)};
    b.hi = {core::canonical_zero(b.hi.x), core::canonical_zero(b.hi.y), core::canonical_zero(b.hi.z)};
    box = core::merge(box, b);
  }
  store_box(n, box);
  return kNone;
}

/// The union of the two children's boxes, given already loaded (the device loads them past its
/// L1 cache, which other multiprocessors' writes do not reach).
HLBVH_HD inline void refit_inner(Node& n, const Node& left, const Node& right) {
  store_box(n, core::merge(load_box(left), load_box(right)));
}

}  // namespace hlbvh::query
