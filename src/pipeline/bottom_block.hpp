// A bottom-level task built depth-first by one CPU thread, straight into output-format nodes.
//
// Same tree as the breadth-first emission (the seed's split at the highest Morton bit that
// separates a range, the same fall-backs for runs of equal codes, the same SAH collapse, the same
// depth-first order), made in one pass from right to left while the task's primitives are in
// cache. The tree over distinct codes is the one whose node between neighbours k and k + 1 sits
// at the height of the highest bit where their codes differ, so a stack of finished right
// subtrees builds it bottom-up with no search: a subtree joins the one to its right when the
// boundary between them is lower than the boundary to its left. A run of equal codes becomes
// one part, built by recursion as the emission does (bottom_split), right child first.
//
// Building right to left makes the depth-first order fall out directly: a node's left subtree is
// finished just below its right subtree, and the node goes just below both, so the block grows
// downward from an end with the task's worst case, 2 * (end - begin) - 1 nodes, free below it
// (the backend's arena gives it: backend/cpu/block_arena.hpp), and its root ends up sub.size
// nodes below that end, where block_at records it. Inner nodes store how far below that end their children
// are; leaves store their first primitive relative to the task's first sorted slot. finalize
// copies the block to its place: a child d below the end goes to the root's output index plus
// sub.size - d, a leaf's first slot moves by the root's first slot (LayoutView::copy_block).
// Used by backends with kBottomBlock > 0 (the CPU).
#pragma once

#include <cstddef>
#include <cstdint>
#include <type_traits>

#include "hlbvh/node.hpp"
#include "core/bits.hpp"
#include "core/prefetch.hpp"
#include "core/sweep_box.hpp"
#include "pipeline/bottom_merge.hpp"
#include "pipeline/bottom_split.hpp"
#include "pipeline/tree_view.hpp"

namespace hlbvh::pipeline {

/// What backends without blocks have for an arena (B::BlockArena where blocks are made).
struct NoBlockArena {};
template <class B, class = void>
struct BlockArenaOf {
  using type = NoBlockArena;
};
template <class B>
struct BlockArenaOf<B, std::void_t<typename B::BlockArena>> {
  using type = typename B::BlockArena;
};

/// Cache lines fetched, from the end down, of a task's codes and boxes.
inline constexpr int kCodeLinesAhead = 4;  // 32 codes
inline constexpr int kBoxLinesAhead = 8;   // 21 boxes: the typical cluster

/// Tasks of at most this many primitives are not fetched ahead: a run of them lies in
/// consecutive lines of the sorted arrays and of the dense root records, which the hardware
/// fetches in sequence, and their dozen prefetches cost about what building them does
/// (emit_bottom on the sphere's 57.7K clusters of 2.8 triangles 2.35 -> 2.19 ms at 2 threads,
/// the robot and samurai even; docs/PERFORMANCE.md, change 94).
inline constexpr std::uint32_t kPrefetchTaskMin = 8;

/// Fetches what bottom task [begin, end) touches first, while the task before it is built (on
/// the host; core::prefetch does nothing on a device). Each small task otherwise starts with a
/// few misses that no instruction count shows (docs/PERFORMANCE.md, changes 76-78; since
/// change 80 its block goes just below the one its thread built before, lines that need no
/// fetch of their own):
/// - the last lines of its sorted codes and boxes, its first code and its middle one, where
///   the binary search for its first split starts (in the tasks that still search for it:
///   build_bottom_block skips it for clusters of distinct codes): the arrays are a few MB, last walked by
///   earlier stages (perf put 24% of the block builder's samples on a leaf's box load;
///   emit_bottom at 2 threads, p10 of 41 rounds: samurai 3.01 -> 2.75 ms, robot 4.71 -> 4.01);
/// - for writing, its root's box, subtree and flag: node `root` (a cluster's own id, or, where
///   the root is node split - 1 for a split yet to be found, the range's middle, where a small
///   task's root most often lies; a line holds 2-3 boxes, 4 subtrees, 64 flags): robot 3.56 ->
///   3.33 ms and 3.73 -> 3.57, samurai 2.63 -> 2.52 and 2.82 -> 2.69 (p10 of 41-51 rounds,
///   before the clusters had ids of their own).
template <class Key>
HLBVH_HD inline void prefetch_bottom_task(const TreeView& tv, const Key* codes, const std::uint8_t* parallel,
                                          std::uint32_t begin, std::uint32_t end, std::uint32_t root) {
  const std::size_t n = end - begin;
  core::prefetch_tail(codes + begin, n * sizeof(Key), kCodeLinesAhead);
  core::prefetch(codes + begin);
  core::prefetch(codes + begin + n / 2);
  core::prefetch_tail(tv.sorted_boxes + begin, n * sizeof(core::Aabb), kBoxLinesAhead);
  const std::uint32_t id = root != core::kInvalid ? root : begin + (end - begin) / 2;
  core::prefetch(tv.node_box + id);
  core::prefetch(tv.node_sub + id);
  core::prefetch(parallel + id);
}

/// `kMerge`: the build merges small ranges (bottom_merge.hpp, TreeView::merge_size > 0). A
/// template parameter, so that the default build's hot loop carries none of it.
template <class Key, bool kMerge>
class BlockBuilder {
  // Boxes travel in the sweep's form (SSE on the host): the same values as core::merge and
  // core::half_area, in fewer instructions.
  using Sweep = core::DefaultSweep;

 public:
  /// A finished subtree: its box, its SAH bookkeeping, and its root's position (its lowest node).
  struct Part {
    Sweep::Box box;
    core::Subtree sub;
    std::uint32_t pos;
    int left_bit;  // while pending in build_distinct: the highest differing bit to its left
  };

  /// The block ends at node `top` of `blocks`, with room for the task's worst case below it;
  /// `first` is the task's first sorted slot.
  BlockBuilder(const TreeView& tv, const Key* codes, std::uint32_t* ids, core::Aabb* boxes, Node* blocks,
               std::size_t top, std::uint32_t first)
      : tv_(tv), codes_(codes), ids_(ids), boxes_(boxes), end_(blocks + top), first_(first) {}

  /// Builds [begin, end), whose first split is `split` (as bottom_split gave it, with
  /// `same_point` as it left it). With merging on, by recursion, which stops at the ranges that
  /// merge as the one-thread tasks do (bottom_split.hpp).
  Part build_task(std::uint32_t begin, std::uint32_t end, std::uint32_t split, bool same_point) {
    if (same_point || codes_[begin] == codes_[end - 1] || kMerge)
      return build_split(begin, end, split, same_point, nullptr);
    return build_distinct(begin, end);
  }

  /// Builds [begin, end) by merging (bottom_merge.hpp), reordering its primitives.
  Part build_merged(std::uint32_t begin, std::uint32_t end) {
    MergeTree t;
    merge_range<Sweep>(tv_, ids_, boxes_, begin, end, t);
    return emit_merged(t, begin, t.root());
  }

 private:
  /// The merged subtree `ref`, right child first, as build_split writes.
  Part emit_merged(const MergeTree& t, std::uint32_t begin, std::uint32_t ref) {
    if (t.is_prim(ref)) return leaf(begin + ref, begin + ref + 1);
    const std::uint32_t k = ref - t.n;
    const Part r = emit_merged(t, begin, t.child[1][k]);
    const Part l = emit_merged(t, begin, t.child[0][k]);
    return join(l, r);
  }

  /// The parts of [begin, end) from right to left: single primitives and runs of equal codes,
  /// joined under the stack discipline described above. The codes of the range differ.
  Part build_distinct(std::uint32_t begin, std::uint32_t end) {
    constexpr int kNone = 64;  // above every bit: nothing to the left
    Part stack[kNone + 1];     // left_bit strictly falls toward the top: at most one per bit
    int sp = 0;
    std::uint32_t i = end;
    Step st = step();  // the loop's state in registers (see Step)
    const Key* codes = codes_;
    while (i > begin) {
      const Key code = codes[i - 1];
      std::uint32_t a = i - 1;
      while (a > begin && codes[a - 1] == code) --a;
      Part cur;
      if (i - a == 1) {
        cur = st.leaf(a, i);
      } else {  // a run of equal codes, by the recursion (rare)
        cursor_ = st.cursor;
        cur = build(a, i, false, nullptr);
        st.cursor = cursor_;
      }
      const int left_bit = a > begin ? core::highest_bit(codes[a - 1] ^ code) : kNone;
      while (sp > 0 && stack[sp - 1].left_bit < left_bit) cur = st.join(cur, stack[--sp]);
      cur.left_bit = left_bit;
      stack[sp++] = cur;
      i = a;
    }
    cursor_ = st.cursor;
    return stack[0];
  }

  /// A range by recursion, the emission's way (bottom_split at every node). `cb`: the exact
  /// centroid bounds of the range when its parent split a run of equal codes, else null.
  Part build(std::uint32_t begin, std::uint32_t end, bool same_point, const core::Aabb* cb) {
    if constexpr (kMerge)
      if (merges(tv_.merge_size, begin, end)) return build_merged(begin, end);
    core::Aabb child_cb[2];
    bool have_child_cb = false;
    const std::uint32_t split = bottom_split(codes_, ids_, boxes_, begin, end, tv_.cost.max_leaf_size, same_point,
                                             cb, child_cb, &have_child_cb);
    return build_split(begin, end, split, same_point, have_child_cb ? child_cb : nullptr);
  }

  /// The same for a range whose split is already known; the right child first, so that the
  /// left one ends just below it.
  Part build_split(std::uint32_t begin, std::uint32_t end, std::uint32_t split, bool same_point,
                   const core::Aabb* child_cb) {
    if (split == 0) return leaf(begin, end);
    const Part r = end - split == 1 ? leaf(split, end) : build(split, end, same_point, child_cb ? &child_cb[1] : nullptr);
    const Part l = split - begin == 1 ? leaf(begin, split) : build(begin, split, same_point, child_cb ? &child_cb[0] : nullptr);
    return join(l, r);
  }

  /// What making a leaf or a join reads and writes, copied out of the builder: a local the
  /// loop keeps in registers. Read through the builder, the cursor, the area scale and the
  /// costs were reloaded after every node's store (SSE stores may alias anything), and the
  /// cursor went through memory from one join to the next on the loop's critical path.
  struct Step {
    Node* end;
    const core::Aabb* sorted_boxes;
    core::AreaScale scale;
    core::CostModel cost;
    std::uint32_t first;
    std::uint32_t cursor;  // the lowest position written (0: the end, nothing yet)

    /// A leaf over [begin, end), just below everything written so far.
    Part leaf(std::uint32_t begin, std::uint32_t stop) {
      const std::uint32_t count = stop - begin;
      Sweep::Box box = Sweep::load(sorted_boxes[begin]);  // TreeView::leaf_box
      for (std::uint32_t k = 1; k < count; ++k) box = Sweep::merge(box, Sweep::load(sorted_boxes[begin + k]));
      --cursor;
      write(cursor, box, begin - first, kLeafFlag | count);
      return {box, core::leaf_subtree(count, Sweep::area(box, scale), cost, begin), cursor, 0};
    }

    /// The node over `l` and the part `r` just above it; `l` is the last part written. A
    /// collapsed node becomes one leaf at the top of the pair's nodes.
    Part join(const Part& l, const Part& r) {
      const Sweep::Box box = Sweep::merge(l.box, r.box);
      bool collapsed = false;
      const core::Subtree sub = core::combine_adjacent(l.sub, r.sub, Sweep::area(box, scale), cost, collapsed);
      if (collapsed) {
        cursor = r.pos + r.sub.size - 1;
        write(cursor, box, l.sub.first - first, kLeafFlag | sub.prims);
      } else {
        cursor = l.pos - 1;
        write(cursor, box, 0u - l.pos, 0u - r.pos);  // distances below the end
      }
      return {box, sub, cursor, 0};
    }

    /// Positions count down from the block's end: position p is node end[p] (p < 0, as unsigned).
    void write(std::uint32_t p, const Sweep::Box& box, std::uint32_t a, std::uint32_t w) const {
      Sweep::store_node(end + static_cast<std::int32_t>(p), box, a, w);
    }
  };
  Step step() const { return {end_, tv_.sorted_boxes, tv_.scale, tv_.cost, first_, cursor_}; }

  /// leaf() and join() for the recursive paths (runs of equal codes, merging), through the
  /// builder's cursor.
  Part leaf(std::uint32_t begin, std::uint32_t end) {
    Step st = step();
    const Part p = st.leaf(begin, end);
    cursor_ = st.cursor;
    return p;
  }
  Part join(const Part& l, const Part& r) {
    Step st = step();
    const Part p = st.join(l, r);
    cursor_ = st.cursor;
    return p;
  }

  const TreeView& tv_;
  const Key* codes_;
  std::uint32_t* ids_;
  core::Aabb* boxes_;
  Node* end_;
  std::uint32_t first_;
  std::uint32_t cursor_ = 0;  // the lowest position written (0: the end, nothing yet)
};

/// Builds a task as a block. The task's root is node `root` when given (a cluster's own id,
/// BuildState::root_base), else node split - 1 as in the breadth-first path, holding the box and
/// subtree its parent reads; a root that is one leaf is linked as a leaf. A task that merges as
/// a whole has node `begin` for its root unless given one (no other node of its range has an
/// id). A task that is cluster `cluster` writes its record into `records` when given, from
/// registers (the caller reading a returned box back stalled on the block's pending stores).
/// Out of line, one call per task: inlined into the stage's loop next to its merging twin, it
/// measured 2M more instructions per robot build. The block goes where `arena` says, and its
/// root's position among the `blocks` into block_at[root id].
template <bool kMerge, class Key, class Arena>
[[gnu::noinline]] void build_bottom_block(const TreeView& tv, const Key* codes, std::uint32_t* ids, core::Aabb* boxes,
                               Node* blocks, Arena* arena, std::uint32_t* block_at, std::uint8_t* parallel,
                               std::uint32_t* external, std::uint32_t slot, std::uint32_t begin, std::uint32_t end,
                               bool same_point, const ClusterRecords* records, std::uint32_t cluster,
                               std::uint32_t root) {
  using Sweep = core::DefaultSweep;
  using Builder = BlockBuilder<Key, kMerge>;
  const auto worst = 2 * (end - begin) - 1;
  // The block's root, now `size` nodes below `top`.
  auto place = [&](std::size_t top, std::uint32_t id, std::uint32_t size) {
    block_at[id] = static_cast<std::uint32_t>(top - size);
    arena->commit(top, worst, size);
  };
  if (kMerge && merges(tv.merge_size, begin, end)) {
    const std::size_t top = arena->reserve(worst);
    Builder b(tv, codes, ids, boxes, blocks, top, begin);
    const typename Builder::Part r = b.build_merged(begin, end);
    const std::uint32_t id = root != core::kInvalid ? root : begin;
    core::store_ref(slot, id, tv.children, external);
    tv.node_box[id] = Sweep::aabb(r.box);
    tv.node_sub[id] = r.sub;
    parallel[id] = kBlockRoot;
    place(top, id, r.sub.size);
    if (records) records->set<Sweep>(cluster, r.box, end - begin);
    return;
  }
  bool sp = same_point;
  // A task of distinct codes under a root id of its own is built by build_distinct (without
  // merging), which finds every split itself: its first split, a binary search, is not needed.
  // (Without an id of its own the root is node split - 1, which needs the split.)
  const bool distinct = !kMerge && root != core::kInvalid && !sp && codes[begin] != codes[end - 1];
  const std::uint32_t split =
      distinct ? begin + 1 : bottom_split(codes, ids, boxes, begin, end, tv.cost.max_leaf_size, sp);
  if (split == 0 && root == core::kInvalid) {  // one leaf, linked as a leaf
    make_bottom_node(tv, external, slot, begin, end, split);
    if (records) records->set<Sweep>(cluster, tv.leaf_box<Sweep>(begin, end - begin), end - begin);
    return;
  }
  // A cluster that is one leaf (split 0) is a block too, of that one node under its own id, so
  // that finalize copies it with the other blocks, in cluster order (its box and primitives
  // read in sequence), instead of the top walk gathering them from the sorted arrays one leaf
  // at a time (on meshes of tiny clusters most of the walk's misses); the builder makes the
  // leaf (build_task with split 0).
  const std::uint32_t id = root != core::kInvalid ? root : split - 1;
  core::store_ref(slot, id, tv.children, external);
  const std::size_t top = arena->reserve(worst);
  Builder b(tv, codes, ids, boxes, blocks, top, begin);
  const typename Builder::Part r = b.build_task(begin, end, split, sp);
  tv.node_box[id] = Sweep::aabb(r.box);
  tv.node_sub[id] = r.sub;
  parallel[id] = kBlockRoot;
  place(top, id, r.sub.size);
  if (records) records->set<Sweep>(cluster, r.box, end - begin);
}

/// Builds the task as a block when the backend makes blocks (kBlock > 0) and the task has at
/// most `block_max` primitives; returns whether it did. `records`, `root`: as build_bottom_block. A
/// function rather than `if constexpr` in the stage's lambda, which nvcc's extended lambdas do
/// not allow.
template <std::uint32_t kBlock, class Key, class Arena>
HLBVH_HD inline bool try_bottom_block(const TreeView& tv, const Key* codes, std::uint32_t* ids, core::Aabb* boxes,
                                      Node* blocks, Arena* arena, std::uint32_t* block_at, std::uint8_t* parallel,
                                      std::uint32_t* external, std::uint32_t slot, std::uint32_t begin,
                                      std::uint32_t end, bool same_point, std::uint32_t block_max,
                                      const ClusterRecords* records, std::uint32_t cluster, std::uint32_t root) {
  if constexpr (kBlock == 0) {
    return false;
  } else {
    if (end - begin > block_max) return false;
    if (tv.merge_size > 0)
      build_bottom_block<true>(tv, codes, ids, boxes, blocks, arena, block_at, parallel, external, slot, begin, end,
                               same_point, records, cluster, root);
    else
      build_bottom_block<false>(tv, codes, ids, boxes, blocks, arena, block_at, parallel, external, slot, begin, end,
                                same_point, records, cluster, root);
    return true;
  }
}

}  // namespace hlbvh::pipeline
