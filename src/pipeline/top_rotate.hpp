// Tree rotations at the top level's upper nodes (Kensler 2008): at a node of at least
// kRotateMinPrims primitives, once its subtree is final, the best of the rotations that lower
// the SAH: a child swapped with a grandchild on the other side, or two grandchildren swapped
// across. The node's own box stays, and a rotation moves whole subtrees between the node's
// children, so only the boxes of the children it rewrites change: their half areas are the
// gain. What lies below (clusters, blocks) is never touched. The greedy result depends only on
// each node's subtree when it is visited, so any children-first order gives the same tree:
// the CPU's depth-first build (top_tree.hpp, top_block.hpp) and a device's levels (bounds.hpp)
// agree, and the small tasks' clustering rotates its nodes as it makes them (top_small.hpp).
#pragma once

#include <cstdint>

#include "core/aabb.hpp"
#include "core/refs.hpp"
#include "pipeline/tree_view.hpp"

namespace hlbvh::pipeline {

/// Nodes with fewer primitives below are not rotated. Lower thresholds gain a little more SAH
/// (robot −0.81% at 64 against −0.70% here) for several times the cost (its emit_top +11%
/// against +3%: the rotations read the boxes of cluster roots that lie far apart);
/// docs/PERFORMANCE.md, change 106.
inline constexpr std::uint32_t kRotateMinPrims = 256;

namespace detail {

/// The references a rotation at `id` may move and their boxes: the children, and each child's
/// children when that child is a top node (only top nodes' children may be rewritten).
struct RotationSite {
  std::uint32_t child[2];
  std::uint32_t grand[2][2];  // kInvalid where the child is not an open top node
  core::Aabb child_box[2];
  core::Aabb grand_box[2][2];
  bool open[2];
};

HLBVH_HD inline float union_area(const core::Aabb& a, const core::Aabb& b, core::AreaScale s) {
  return core::half_area(core::merge(a, b), s);
}

}  // namespace detail

/// rotate_top_node() past its threshold, out of line: inlined into the small tasks' clustering
/// loop, its code slowed that loop where no node reached the threshold.
__attribute__((noinline)) HLBVH_HD inline bool rotate_top_node_at(const TreeView& tv, std::uint8_t* flags,
                                                                  std::uint32_t id) {
  detail::RotationSite r;
  for (int s = 0; s < 2; ++s) {
    r.child[s] = tv.children[2 * id + s];
    r.child_box[s] = tv.box_of(r.child[s]);
    r.open[s] = tv.is_top(r.child[s]) && tv.node_sub[r.child[s]].size > 1;  // an inner, uncollapsed top node
    for (int g = 0; g < 2; ++g) {
      r.grand[s][g] = r.open[s] ? tv.children[2 * r.child[s] + g] : core::kInvalid;
      if (r.open[s]) r.grand_box[s][g] = tv.box_of(r.grand[s][g]);
    }
  }
  // What each choice changes of the SAH: only the nodes whose children change get new boxes
  // (a subtree that moves keeps its own), so a choice's gain is the change of their half areas.
  const core::AreaScale sc = tv.scale;
  float best = 0.0f;
  int kind = -1, side = 0, g_keep = 0, g_other = 0;
  for (int s = 0; s < 2; ++s) {
    if (!r.open[s]) continue;
    const int o = 1 - s;
    const float before = core::half_area(r.child_box[s], sc);
    for (int g = 0; g < 2; ++g) {
      // kind 0: the other child moves under child s in place of grandchild (s, g), which
      // moves up in its place.
      const float gain = detail::union_area(r.grand_box[s][1 - g], r.child_box[o], sc) - before;
      if (gain < best) {
        best = gain;
        kind = 0;
        side = s;
        g_keep = 1 - g;
      }
    }
  }
  if (r.open[0] && r.open[1]) {
    const float before = core::half_area(r.child_box[0], sc) + core::half_area(r.child_box[1], sc);
    for (int g = 0; g < 2; ++g) {
      // kind 1: grandchild (0, 1) swaps with grandchild (1, g): left (g00, g1g), right (g01,
      // g1(1-g)).
      const float gain = detail::union_area(r.grand_box[0][0], r.grand_box[1][g], sc) +
                         detail::union_area(r.grand_box[0][1], r.grand_box[1][1 - g], sc) - before;
      if (gain < best) {
        best = gain;
        kind = 1;
        g_other = g;
      }
    }
  }
  if (kind < 0) return false;
  if (kind == 0) {
    // Child `side` keeps grandchild g_keep and takes the other child; the grandchild it gives
    // up takes that child's place under `id`. Left-right order: the kept grandchild first.
    const int o = 1 - side;
    const std::uint32_t c = r.child[side];
    const std::uint32_t up = r.grand[side][1 - g_keep];
    tv.children[2 * c] = r.grand[side][g_keep];
    tv.children[2 * c + 1] = r.child[o];
    tv.children[2 * id + o] = up;
    if (flags) flags[c] = flags[id];
    tv.update(c, true);
  } else {
    const std::uint32_t l = r.child[0], rt = r.child[1];
    tv.children[2 * l] = r.grand[0][0];
    tv.children[2 * l + 1] = r.grand[1][g_other];
    tv.children[2 * rt] = r.grand[0][1];
    tv.children[2 * rt + 1] = r.grand[1][1 - g_other];
    if (flags) flags[l] = flags[rt] = flags[id];
    tv.update(l, true);
    tv.update(rt, true);
  }
  tv.update(id, false);
  return true;
}

/// Applies node `id`'s best rotation if it has at least tv.rotate_min_prims primitives and a
/// rotation lowers the SAH strictly; returns whether it did. The node's subtree must be final
/// (children first) and its record current. `flags` (BuildState::parallel), unless null: a
/// node whose children change takes the flag of `id`, so that a walk which follows the flags
/// still finds every node (null where every node involved is a one-thread node already).
/// Records (box, subtree, left child) of the changed nodes are made again.
HLBVH_HD inline bool rotate_top_node(const TreeView& tv, std::uint8_t* flags, std::uint32_t id) {
  if (!tv.is_top(id) || tv.node_sub[id].prims < tv.rotate_min_prims) return false;
  return rotate_top_node_at(tv, flags, id);
}

/// A top node whose children are final made final itself: its box and record from them
/// (TreeView::update), then its rotation.
HLBVH_HD inline void finish_top_node(const TreeView& tv, std::uint8_t* flags, std::uint32_t id) {
  tv.update(id, true);
  rotate_top_node(tv, flags, id);
}

}  // namespace hlbvh::pipeline
