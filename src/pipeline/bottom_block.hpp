// A bottom-level task built depth-first by one CPU thread, straight into output-format nodes.
//
// Same tree as the breadth-first emission (the same bottom_split at every node, the same SAH
// collapse, the same depth-first order), but made in one recursive pass while the task's
// primitives are in cache: each node is split, its children built, then its box and subtree
// combined on the way back up; a collapsed subtree rewinds the cursor and becomes one leaf.
// The nodes land in a scratch block with indices relative to the block (inner: children;
// leaf: first primitive relative to the task's first sorted slot); finalize copies the block to
// its place and adds the offsets. Used by backends with kBottomBlock > 0 (the CPU); a task's
// block occupies scratch nodes [2 * begin, 2 * end - 1), so blocks never overlap.
#pragma once

#include <cstdint>

#include "hlbvh/node.hpp"
#include "core/sweep_box.hpp"
#include "pipeline/bottom_split.hpp"
#include "pipeline/tree_view.hpp"

namespace hlbvh::pipeline {

template <class Key>
class BlockBuilder {
  // Boxes travel up the recursion in the sweep's form (SSE on the host): the same values as
  // core::merge and core::half_area, in fewer instructions.
  using Sweep = core::DefaultSweep;

 public:
  struct Result {
    Sweep::Box box;
    core::Subtree sub;
  };

  BlockBuilder(const TreeView& tv, const Key* codes, std::uint32_t* ids, core::Aabb* boxes, Node* block,
               std::uint32_t first)
      : tv_(tv), codes_(codes), ids_(ids), boxes_(boxes), block_(block), first_(first) {}

  /// Builds [begin, end) at the cursor; returns its box and subtree. The subtree's size is the
  /// number of block nodes it occupies. `cb` is the exact bounds of the range's centroids when
  /// the parent learned them (it split a run of equal codes), else null.
  Result build(std::uint32_t begin, std::uint32_t end, bool same_point, const core::Aabb* cb) {
    core::Aabb child_cb[2];
    bool have_child_cb = false;
    const std::uint32_t split = bottom_split(codes_, ids_, boxes_, begin, end, tv_.cost.max_leaf_size, same_point,
                                             cb, child_cb, &have_child_cb);
    return build_split(begin, end, split, same_point, have_child_cb ? child_cb : nullptr);
  }

  /// The same for a range whose split is already known (`same_point` as bottom_split left it).
  Result build_split(std::uint32_t begin, std::uint32_t end, std::uint32_t split, bool same_point,
                     const core::Aabb* child_cb) {
    const std::uint32_t at = cursor_++;
    if (split == 0) return leaf(at, begin, end);
    // Single primitives (about half of all ranges) become leaves without a call.
    const Result l = split - begin == 1 ? leaf(cursor_++, begin, split)
                                        : build(begin, split, same_point, child_cb ? &child_cb[0] : nullptr);
    const std::uint32_t right = cursor_;
    const Result r = end - split == 1 ? leaf(cursor_++, split, end)
                                      : build(split, end, same_point, child_cb ? &child_cb[1] : nullptr);
    const Sweep::Box box = Sweep::merge(l.box, r.box);
    bool collapsed = false;
    const core::Subtree sub = core::combine(l.sub, r.sub, Sweep::area(box, tv_.scale), tv_.cost, collapsed);
    if (collapsed) {
      cursor_ = at + 1;
      write(at, box, begin - first_, kLeafFlag | (end - begin));
    } else {
      write(at, box, at + 1, right);
    }
    return {box, sub};
  }

 private:
  Result leaf(std::uint32_t at, std::uint32_t begin, std::uint32_t end) {
    const std::uint32_t count = end - begin;
    const Sweep::Box box = tv_.leaf_box<Sweep>(begin, count);
    write(at, box, begin - first_, kLeafFlag | count);
    return {box, core::leaf_subtree(count, Sweep::area(box, tv_.scale), tv_.cost, begin)};
  }
  void write(std::uint32_t at, const Sweep::Box& box, std::uint32_t a, std::uint32_t w) {
    Sweep::store_node(block_ + at, box, a, w);
  }

  const TreeView& tv_;
  const Key* codes_;
  std::uint32_t* ids_;
  core::Aabb* boxes_;
  Node* block_;
  std::uint32_t first_;
  std::uint32_t cursor_ = 0;
};

/// Builds a task as a block. The task's root is node split - 1 as in the breadth-first path,
/// holding the box and subtree its parent reads; a root that is one leaf is linked as a leaf.
template <class Key>
inline void build_bottom_block(const TreeView& tv, const Key* codes, std::uint32_t* ids, core::Aabb* boxes,
                               Node* blocks, std::uint8_t* parallel, std::uint32_t* external, std::uint32_t slot,
                               std::uint32_t begin, std::uint32_t end, bool same_point) {
  bool sp = same_point;
  const std::uint32_t split = bottom_split(codes, ids, boxes, begin, end, tv.cost.max_leaf_size, sp);
  const std::uint32_t id = make_bottom_node(tv, external, slot, begin, end, split);
  if (id == core::kInvalid) return;
  BlockBuilder<Key> b(tv, codes, ids, boxes, blocks + 2 * static_cast<std::size_t>(begin), begin);
  const typename BlockBuilder<Key>::Result r = b.build_split(begin, end, split, sp, nullptr);
  tv.node_box[id] = core::DefaultSweep::aabb(r.box);
  tv.node_sub[id] = r.sub;
  parallel[id] = kBlockRoot;
}

/// Builds the task as a block when the backend makes blocks (kBlock > 0) and the task fits;
/// returns whether it did. A function rather than `if constexpr` in the stage's lambda, which
/// nvcc's extended lambdas do not allow.
template <std::uint32_t kBlock, class Key>
HLBVH_HD inline bool try_bottom_block(const TreeView& tv, const Key* codes, std::uint32_t* ids, core::Aabb* boxes,
                                      Node* blocks, std::uint8_t* parallel, std::uint32_t* external,
                                      std::uint32_t slot, std::uint32_t begin, std::uint32_t end, bool same_point) {
  if constexpr (kBlock == 0) {
    return false;
  } else {
    if (end - begin > kBlock) return false;
    build_bottom_block(tv, codes, ids, boxes, blocks, parallel, external, slot, begin, end, same_point);
    return true;
  }
}

}  // namespace hlbvh::pipeline
