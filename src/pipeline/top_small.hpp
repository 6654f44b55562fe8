// A top-level task small enough for one thread: the whole binned-SAH subtree over its clusters
// built serially, in the spirit of the seed's small tasks finished inside one block.
#pragma once

#include <cstdint>

#include "core/refs.hpp"
#include "core/sah_bins.hpp"
#include "pipeline/tree_view.hpp"

namespace hlbvh::pipeline {

/// Tasks of at most this many clusters are finished by one thread.
inline constexpr std::uint32_t kSmallTopTask = 64;

struct TopTask {
  std::uint32_t slot;
  std::uint32_t begin;  // range of positions in the cluster permutation
  std::uint32_t end;
  std::uint32_t pad;
  core::Aabb cbounds;   // bounds of the clusters' centroids (may be loose after a count split)
};

/// What the top level reads and writes, by value for device lambdas.
struct TopView {
  TreeView tree;
  std::uint32_t* perm;               // cluster ids, partitioned in place level by level
  const core::Aabb* cluster_box;
  const std::uint32_t* cluster_prims;
  std::uint32_t* external;           // cluster roots [0, C), tree root at C
  std::uint8_t* small_root;
  int bins;

  HLBVH_HD void link(std::uint32_t slot, std::uint32_t ref) const {
    core::store_ref(slot, ref, tree.children, external);
  }
  /// The node over positions [begin, end) that splits at m.
  HLBVH_HD std::uint32_t node_id(std::uint32_t m) const { return tree.top_base + m - 1; }
};

HLBVH_HD inline void build_small_top(const TopView& v, std::uint32_t slot, std::uint32_t begin,
                                     std::uint32_t end) {
  struct Frame {
    std::uint32_t slot, begin, end;
  };
  Frame stack[kSmallTopTask];
  std::uint32_t created[kSmallTopTask];
  std::uint32_t tmp[kSmallTopTask];
  core::Bin bins[3 * core::kMaxBins];
  int sp = 0, nc = 0;
  stack[sp++] = {slot, begin, end};
  while (sp > 0) {
    const Frame f = stack[--sp];
    const std::uint32_t k = f.end - f.begin;
    if (k == 1) {
      v.link(f.slot, v.external[v.perm[f.begin]]);
      continue;
    }
    // Step: bounds of the boxes and centroids, then bins along all three axes.
    core::Aabb box = core::empty_box(), cb = core::empty_box();
    for (std::uint32_t p = f.begin; p < f.end; ++p) {
      const core::Aabb& b = v.cluster_box[v.perm[p]];
      box = core::merge(box, b);
      cb = core::merge(cb, core::centroid(b));
    }
    const core::BinFrame frame = core::make_bin_frame(cb, v.bins);
    for (int i = 0; i < 3 * v.bins; ++i) bins[i] = core::empty_bin();
    for (std::uint32_t p = f.begin; p < f.end; ++p) {
      const std::uint32_t c = v.perm[p];
      const core::Vec3 cen = core::centroid(v.cluster_box[c]);
      for (int axis = 0; axis < 3; ++axis)
        core::bin_add(bins[axis * v.bins + core::bin_index(frame, cen, axis)], v.cluster_box[c], cen,
                      v.cluster_prims[c]);
    }
    const core::BinSplit split = core::best_bin_split(bins, v.bins, v.tree.scale);

    // Step: stable partition (order kept, so the result never depends on timing).
    std::uint32_t nl = k / 2;  // no useful boundary: split by count
    if (split.valid) {
      nl = 0;
      std::uint32_t nr = 0;
      for (std::uint32_t p = f.begin; p < f.end; ++p) {
        const std::uint32_t c = v.perm[p];
        if (core::bin_index(frame, core::centroid(v.cluster_box[c]), split.axis) <= split.bin) tmp[nl++] = c;
      }
      for (std::uint32_t p = f.begin; p < f.end; ++p) {
        const std::uint32_t c = v.perm[p];
        if (core::bin_index(frame, core::centroid(v.cluster_box[c]), split.axis) > split.bin) tmp[nl + nr++] = c;
      }
      for (std::uint32_t j = 0; j < k; ++j) v.perm[f.begin + j] = tmp[j];
    }
    const std::uint32_t m = f.begin + nl;
    const std::uint32_t id = v.node_id(m);
    v.link(f.slot, id);
    v.tree.node_box[id] = box;
    if (nc == 0) v.small_root[id] = 1;
    created[nc++] = id;
    stack[sp++] = {core::child_slot(id, 1), m, f.end};
    stack[sp++] = {core::child_slot(id, 0), f.begin, m};
  }
  // Step: subtrees bottom-up; children were created after their parents.
  for (int j = nc - 1; j >= 0; --j) v.tree.update(created[j], false);
}

}  // namespace hlbvh::pipeline
