// Stage 7, bounds: node boxes and SAH subtrees bottom-up, one launch per level from the deepest.
// Here the leaves are chosen by SAH: a subtree of at most max_leaf_size primitives becomes one
// leaf when that costs no more (core/subtree.hpp).
#pragma once

#include <utility>
#include <vector>

#include "core/emit.hpp"
#include "pipeline/build_state.hpp"
#include "pipeline/top_rotate.hpp"
#include "pipeline/tree_view.hpp"

namespace hlbvh::pipeline {

/// Makes every node of a level list final, deepest level first: its box and record from its
/// children, and, given the top level's flags, then its rotation (top_rotate.hpp; the nodes of
/// one level own disjoint subtrees).
template <class B>
void update_levels_bottom_up(B& be, const TreeView& tv, const std::uint32_t* levels,
                             const std::vector<std::uint32_t>& offsets, std::uint8_t* top_flags) {
  for (std::size_t l = offsets.size() - 1; l-- > 0;) {
    const std::uint32_t* level = levels + offsets[l];
    be.for_each(offsets[l + 1] - offsets[l], [=] HLBVH_LAMBDA(std::uint32_t i) {
      const std::uint32_t id = level[i];
      if (id == core::kInvalid) return;
      if (top_flags)
        finish_top_node(tv, top_flags, id);
      else
        tv.update(id, true);
    });
  }
}

/// Bottom level: boxes and subtrees of every bottom node, then each cluster's box and primitive
/// count for the top level.
template <class B, class Key>
void bottom_bounds(B& be, BuildState<B, Key>& s) {
  const TreeView tv = tree_view(s);
  update_levels_bottom_up(be, tv, s.bottom_levels.data(), s.bottom_level_offsets, nullptr);

  // Step: what the top level reads of the clusters that emit_bottom did not finish on its
  // first level (there, task k is cluster k and its entry a node id).
  const std::uint32_t c = s.num_clusters;
  const std::uint32_t* first_level = s.bottom_levels.data();
  const ClusterRecords records = cluster_records(s);
  const std::uint32_t* ext = s.external.data();
  const std::uint32_t* cb = s.cluster_begin.data();
  be.for_each(c, [=] HLBVH_LAMBDA(std::uint32_t k) {
    if (first_level[k] == core::kInvalid) return;
    records.set(k, tv.info(ext[k]).box, cb[k + 1] - cb[k]);
  });
}

/// Lists the level-pass nodes again by depth, from the root down, after rotations moved some
/// of them to other depths: finalize visits these lists top-down, a parent's level before its
/// children's.
template <class B, class Key>
void relist_top_levels(B& be, BuildState<B, Key>& s) {
  const TreeView tv = tree_view(s);
  const std::uint8_t* flags = s.parallel.data();
  std::uint32_t* levels = s.top_levels.data();  // room for every top node: C - 1 >= their count
  be.write(levels, s.root);
  std::vector<std::uint32_t> offsets{0u, 1u};
  for (;;) {
    const std::uint32_t b = offsets[offsets.size() - 2], e = offsets.back();
    const std::uint32_t* in = levels + b;
    const std::uint32_t pushed = be.template push_queue<std::uint32_t, 2>(
        e - b,
        [=] HLBVH_LAMBDA(std::uint32_t i) {
          core::Emit<std::uint32_t, 2> out;
          for (std::uint32_t side = 0; side < 2; ++side) {
            const std::uint32_t c = tv.children[2 * in[i] + side];
            if (tv.is_top(c) && flags[c] == kLevelNode) out.push(c);
          }
          return out;
        },
        levels + e);
    if (pushed == 0) break;
    offsets.push_back(e + pushed);
  }
  s.top_level_offsets = std::move(offsets);
}

/// Top level: boxes and subtrees of the top nodes built level by level (a sampled task's bins
/// do not cover all of its clusters, so the boxes come from the children), each node then
/// rotated, and the levels listed again.
template <class B, class Key>
void top_bounds(B& be, BuildState<B, Key>& s) {
  if (s.top_level_offsets.size() < 2) return;
  update_levels_bottom_up(be, tree_view(s), s.top_levels.data(), s.top_level_offsets, s.parallel.data());
  relist_top_levels(be, s);
}

}  // namespace hlbvh::pipeline
