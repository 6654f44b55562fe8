// A by-value view of the build-time tree that device lambdas can capture: raw pointers only.
#pragma once

#include <cstdint>

#include "core/aabb.hpp"
#include "core/refs.hpp"
#include "core/subtree.hpp"
#include "core/sweep_box.hpp"

namespace hlbvh::pipeline {

/// Flags of an inner node (BuildState::parallel): visited by a level pass, by the thread that
/// visits its parent, or the root of a depth-first block that finalize copies whole.
inline constexpr std::uint8_t kSerialNode = 0;
inline constexpr std::uint8_t kLevelNode = 1;
inline constexpr std::uint8_t kBlockRoot = 2;

/// Where finalize puts an inner node: its output index and its first slot in prim_order, in
/// one record so that a node's place costs one cache line to write and one to read.
struct NodePlace {
  std::uint32_t dfs;
  std::uint32_t offset;
};

struct ChildInfo {
  core::Aabb box;
  core::Subtree sub;
};

/// A top node's left child: its output nodes and primitives, which place both children in the
/// depth-first layout. Kept by top node, next to each other: finalize's walk over the top level
/// reads these instead of the subtree records of the cluster roots below, which lie far apart
/// among the bottom nodes (one miss each: 38% of that walk's time samples).
struct LeftChild {
  std::uint32_t size;
  std::uint32_t prims;
};

/// What the top level reads of each cluster: its root's box, that box's centroid, and its
/// primitive count.
struct ClusterRecords {
  core::Aabb* box;
  core::Vec3* centroid;
  std::uint32_t* prims;

  /// Cluster c's record from its root's box in `Sweep`'s form (the centroid as core::centroid).
  template <class Sweep = core::ScalarSweep>
  HLBVH_HD void set(std::uint32_t c, const typename Sweep::Box& b, std::uint32_t count) const {
    Sweep::store(box + c, b);
    centroid[c] = Sweep::aabb(Sweep::centroid_point(b)).lo;
    prims[c] = count;
  }
};

struct TreeView {
  std::uint32_t* children;
  core::Aabb* node_box;
  core::Subtree* node_sub;
  std::uint32_t* leaf_count;
  const core::Aabb* sorted_boxes;
  LeftChild* top_left;  // by top node, id - top_base
  std::uint32_t top_base;
  core::CostModel cost;
  core::AreaScale scale;
  std::uint32_t merge_size;  // bottom ranges of 2 to this many primitives are built by merging
  std::uint32_t rotate_min_prims;  // top nodes of at least this many primitives are rotated

  /// The box of a leaf, in the box form of `Sweep` (core/sweep_box.hpp).
  template <class Sweep = core::ScalarSweep>
  HLBVH_HD typename Sweep::Box leaf_box(std::uint32_t first, std::uint32_t count) const {
    typename Sweep::Box b = Sweep::load(sorted_boxes[first]);
    for (std::uint32_t k = 1; k < count; ++k) b = Sweep::merge(b, Sweep::load(sorted_boxes[first + k]));
    return b;
  }

  /// Box and subtree of what a reference names. Leaves are not stored: their box comes from
  /// their primitives, at most max_leaf_size of them.
  HLBVH_HD ChildInfo info(std::uint32_t ref) const {
    if (core::is_leaf_ref(ref)) {
      const std::uint32_t first = core::ref_index(ref);
      const core::Aabb b = leaf_box(first, leaf_count[first]);
      return {b, subtree_of<core::ScalarSweep>(ref, b)};
    }
    return {node_box[ref], node_sub[ref]};
  }

  /// The box of what a reference names (info() without the subtree).
  HLBVH_HD core::Aabb box_of(std::uint32_t ref) const {
    if (!core::is_leaf_ref(ref)) return node_box[ref];
    const std::uint32_t first = core::ref_index(ref);
    return leaf_box(first, leaf_count[first]);
  }

  /// Computes an inner node's subtree from its children (its box must be set, or is set here
  /// when `set_box`): the bottom-up step of the bounds stage.
  HLBVH_HD void update(std::uint32_t id, bool set_box) const {
    const ChildInfo l = info(children[2 * id]);
    const ChildInfo r = info(children[2 * id + 1]);
    if (set_box) node_box[id] = core::merge(l.box, r.box);
    bool collapsed = false;
    node_sub[id] = core::combine(l.sub, r.sub, core::half_area(node_box[id], scale), cost, collapsed);
    keep_left(id, l.sub);
  }

  /// update() for a node whose children's boxes the caller holds in `Sweep`'s form (with
  /// `merged`, the node's): a leaf child's subtree comes from its box instead of its primitives'.
  template <class Sweep>
  HLBVH_HD void update_from_boxes(std::uint32_t id, const typename Sweep::Box& left, const typename Sweep::Box& right,
                                  const typename Sweep::Box& merged) const {
    bool collapsed = false;
    const core::Subtree l = subtree_of<Sweep>(children[2 * id], left);
    node_sub[id] = core::combine(l, subtree_of<Sweep>(children[2 * id + 1], right), Sweep::area(merged, scale), cost,
                                 collapsed);
    keep_left(id, l);
  }
  /// A top node's record of its left child (`LeftChild`); bottom nodes keep none.
  HLBVH_HD void keep_left(std::uint32_t id, const core::Subtree& left) const {
    if (id >= top_base) top_left[id - top_base] = {left.size, left.prims};
  }
  /// The subtree of what a reference names, given its box in `Sweep`'s form.
  template <class Sweep>
  HLBVH_HD core::Subtree subtree_of(std::uint32_t ref, const typename Sweep::Box& box) const {
    if (!core::is_leaf_ref(ref)) return node_sub[ref];
    const std::uint32_t first = core::ref_index(ref);
    return core::leaf_subtree(leaf_count[first], Sweep::area(box, scale), cost, first);
  }

  HLBVH_HD bool is_top(std::uint32_t ref) const { return !core::is_leaf_ref(ref) && ref >= top_base; }
};

}  // namespace hlbvh::pipeline
