// Where a bottom-level task splits: the seed's spatial median over Morton bits, with the
// fall-backs for runs of equal codes. Shared by the queue path and the one-thread path.
#pragma once

#include <cstdint>

#include "core/split_equal.hpp"
#include "core/split_search.hpp"
#include "core/refs.hpp"
#include "pipeline/bottom_merge.hpp"
#include "pipeline/tree_view.hpp"

namespace hlbvh::pipeline {

/// Tasks of at most this many primitives finish their whole subtree in one thread.
inline constexpr std::uint32_t kSerialBottomTask = 32;
static_assert(kMaxBottomMerge <= kSerialBottomTask, "a device merges a range inside a one-thread task");

/// The first index of the right child, or 0 when [begin, end) becomes one leaf. `same_point`
/// says the centroids of the range are known to coincide; it is set when that is found, so the
/// children of a count split do not look again. A caller that recurses may pass `cb`, the exact
/// centroid bounds of the range when its parent found them, and `child_cb` to receive those of
/// the children after a split of equal codes (`*have_child_cb` says whether it got them): the
/// same split, without a pass over the range to find its bounds.
template <class Key>
HLBVH_HD inline std::uint32_t bottom_split(const Key* codes, std::uint32_t* ids, core::Aabb* boxes,
                                           std::uint32_t begin, std::uint32_t end, std::uint32_t max_leaf,
                                           bool& same_point, const core::Aabb* cb = nullptr,
                                           core::Aabb* child_cb = nullptr, bool* have_child_cb = nullptr) {
  const std::uint32_t size = end - begin;
  if (size <= 1) return 0u;
  std::uint32_t split = 0;
  if (!same_point) {
    const core::SplitChoice sc = core::choose_bit_split(codes, begin, end);
    if (sc.found) {
      split = sc.split;
    } else {
      core::Aabb unused[2];
      const core::Aabb bounds = cb ? *cb : core::centroid_bounds(boxes, begin, end);
      split = core::split_equal_codes_in(ids, boxes, begin, end, bounds, child_cb ? child_cb : unused);
      if (have_child_cb) *have_child_cb = split != 0;
    }
    same_point = split == 0;
  }
  if (split == 0 && size > max_leaf) split = begin + size / 2;  // all at one point: by count
  return split;
}

/// Makes the node of a task: a leaf, or inner node split - 1 linked into its slot.
HLBVH_HD inline std::uint32_t make_bottom_node(const TreeView& tv, std::uint32_t* external, std::uint32_t slot,
                                               std::uint32_t begin, std::uint32_t end, std::uint32_t split) {
  if (split == 0) {
    tv.leaf_count[begin] = end - begin;
    core::store_ref(slot, core::leaf_ref(begin), tv.children, external);
    return core::kInvalid;
  }
  core::store_ref(slot, split - 1, tv.children, external);
  return split - 1;
}

/// Links the nodes of a merged range [begin, begin + t.n) (bottom_merge.hpp) into `slot`: inner
/// node k gets id begin + mid - 1, the id of the split at its right child's first slot, as the
/// spatial median numbers its nodes. Appends the ids to `created` parents first.
HLBVH_HD inline void link_merge_tree(const TreeView& tv, std::uint32_t* external, std::uint32_t slot,
                                     std::uint32_t begin, const MergeTree& t, std::uint32_t* created, int& nc) {
  auto id_of = [&](std::uint32_t k) { return begin + t.mid[k] - 1; };
  core::store_ref(slot, id_of(t.n - 2), tv.children, external);
  for (std::uint32_t k = t.n - 1; k-- > 0;) {
    const std::uint32_t id = id_of(k);
    for (std::uint32_t side = 0; side < 2; ++side) {
      const std::uint32_t c = t.child[side][k];
      std::uint32_t ref;
      if (t.is_prim(c)) {
        tv.leaf_count[begin + c] = 1;
        ref = core::leaf_ref(begin + c);
      } else {
        ref = id_of(c - t.n);
      }
      tv.children[2 * id + side] = ref;
    }
    created[nc++] = id;
  }
}

/// The whole subtree of a small task, in one thread: splits top-down, then boxes and SAH
/// subtrees bottom-up while the primitives are still in cache. Ranges small enough are merged
/// (bottom_merge.hpp) instead of split.
template <class Key>
HLBVH_HD inline void build_small_bottom(const TreeView& tv, const Key* codes, std::uint32_t* ids,
                                        core::Aabb* boxes, std::uint32_t* external, std::uint32_t slot,
                                        std::uint32_t begin, std::uint32_t end, bool same_point) {
  struct Frame {
    std::uint32_t slot, begin, end;
    bool same_point;
  };
  Frame stack[kSerialBottomTask];
  std::uint32_t created[kSerialBottomTask];
  int sp = 0, nc = 0;
  stack[sp++] = {slot, begin, end, same_point};
  while (sp > 0) {
    Frame f = stack[--sp];
    if (merges(tv.merge_size, f.begin, f.end)) {
      MergeTree t;
      merge_range(tv, ids, boxes, f.begin, f.end, t);
      link_merge_tree(tv, external, f.slot, f.begin, t, created, nc);
      continue;
    }
    const std::uint32_t split = bottom_split(codes, ids, boxes, f.begin, f.end, tv.cost.max_leaf_size, f.same_point);
    const std::uint32_t id = make_bottom_node(tv, external, f.slot, f.begin, f.end, split);
    if (id == core::kInvalid) continue;
    created[nc++] = id;
    stack[sp++] = {core::child_slot(id, 1), split, f.end, f.same_point};
    stack[sp++] = {core::child_slot(id, 0), f.begin, split, f.same_point};
  }
  for (int j = nc - 1; j >= 0; --j) tv.update(created[j], true);
}

}  // namespace hlbvh::pipeline
