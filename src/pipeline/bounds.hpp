// Stage 7, bounds: node boxes and SAH subtrees bottom-up, one launch per level from the deepest.
// Here the leaves are chosen by SAH: a subtree of at most max_leaf_size primitives becomes one
// leaf when that costs no more (core/subtree.hpp).
#pragma once

#include "pipeline/build_state.hpp"
#include "pipeline/tree_view.hpp"

namespace hlbvh::pipeline {

/// Runs update() over the levels of a level list, deepest first.
template <class B>
void update_levels_bottom_up(B& be, const TreeView& tv, const std::uint32_t* levels,
                             const std::vector<std::uint32_t>& offsets, bool set_box) {
  for (std::size_t l = offsets.size() - 1; l-- > 0;) {
    const std::uint32_t* level = levels + offsets[l];
    be.for_each(offsets[l + 1] - offsets[l], [=] HLBVH_LAMBDA(std::uint32_t i) {
      const std::uint32_t id = level[i];
      if (id != core::kInvalid) tv.update(id, set_box);
    });
  }
}

/// Bottom level: boxes and subtrees of every bottom node, then each cluster's box and primitive
/// count for the top level.
template <class B, class Key>
void bottom_bounds(B& be, BuildState<B, Key>& s) {
  const TreeView tv = tree_view(s);
  update_levels_bottom_up(be, tv, s.bottom_levels.data(), s.bottom_level_offsets, true);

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

/// Top level: boxes and subtrees of the top nodes built level by level (a sampled task's bins
/// do not cover all of its clusters, so the boxes come from the children).
template <class B, class Key>
void top_bounds(B& be, BuildState<B, Key>& s) {
  if (s.top_level_offsets.size() < 2) return;
  update_levels_bottom_up(be, tree_view(s), s.top_levels.data(), s.top_level_offsets, true);
}

}  // namespace hlbvh::pipeline
