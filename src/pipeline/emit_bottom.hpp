// Stage 5, emit bottom: per cluster, a spatial-median hierarchy over the remaining Morton bits,
// breadth-first through work queues. A task (slot, begin, end) finds its split by one binary
// search and pushes its two children to the next queue. Where the bits run out (a run of equal
// codes) the range is split at the spatial median of its own centroid bounds instead, which is
// the Morton split of a grid fitted to that range. A single primitive becomes a leaf, and so do
// primitives at one point that fit in a leaf (more are split by count). Tasks of at most
// kSerialBottomTask primitives build their whole subtree in one thread, boxes included: the last
// levels hold most nodes, and this keeps them in cache and out of the level loop. Backends with
// kBottomBlock > 0 (the CPU) go further: tasks up to that size are built depth-first into
// output-format blocks (pipeline/bottom_block.hpp), the same tree in one pass.
#pragma once

#include <algorithm>
#include <optional>
#include <utility>

#include "core/emit.hpp"
#include "pipeline/bottom_block.hpp"
#include "pipeline/bottom_split.hpp"
#include "pipeline/build_state.hpp"
#include "pipeline/tree_view.hpp"

namespace hlbvh::pipeline {

struct BottomTask {
  std::uint32_t slot;  // where the reference to this node goes (core/refs.hpp)
  std::uint32_t begin;
  std::uint32_t end;
  std::uint32_t same_point;  // 1: every centroid of the range is known to be the same point
};

template <class B, class Key>
void allocate_nodes(B& be, BuildState<B, Key>& s) {
  const std::uint32_t n = s.n, c = s.num_clusters;
  // Backends that make blocks give each cluster an id of its own for the root of its block:
  // the records of the roots lie dense, in cluster order, instead of one to a cache line among
  // the bottom node ids (which the blocks' inner nodes do not use).
  s.root_base = n - 1;
  s.top_base = s.root_base + (B::kBottomBlock > 0 ? c : 0u);
  s.node_capacity = s.top_base + (c - 1);
  s.children = be.template alloc<std::uint32_t>(2 * static_cast<std::size_t>(s.node_capacity));
  s.node_box = be.template alloc<core::Aabb>(s.node_capacity);
  s.node_sub = be.template alloc<core::Subtree>(s.node_capacity);
  s.top_left = be.template alloc<LeftChild>(c - 1);
  s.parallel = be.template alloc<std::uint8_t>(s.node_capacity);
  be.fill(s.parallel.data(), s.node_capacity, kSerialNode);
  s.leaf_count = be.template alloc<std::uint32_t>(n);
  s.external = be.template alloc<std::uint32_t>(c + 1);
  s.cluster_box = be.template alloc<core::Aabb>(c);
  s.cluster_prims = be.template alloc<std::uint32_t>(c);
  s.cluster_centroid = be.template alloc<core::Vec3>(c);
}

template <class B, class Key>
void emit_bottom(B& be, BuildState<B, Key>& s) {
  allocate_nodes(be, s);
  const std::uint32_t n = s.n;
  constexpr std::uint32_t kBlock = B::kBottomBlock;
  std::uint32_t block_max = 0;
  using Arena = typename BlockArenaOf<B>::type;
  std::optional<Arena> arena_store;
  if constexpr (kBlock > 0) {
    // At most 2^28 primitives (build_params.hpp) and 4096 threads: positions fit 32 bits.
    arena_store.emplace(n, be.threads());
    s.blocks = be.template alloc<Node>(arena_store->capacity());
    s.block_at = be.template alloc<std::uint32_t>(s.top_base);
    block_max = be.bottom_block_size(n);
  }
  Arena* arena = arena_store ? &*arena_store : nullptr;
  Node* blocks = s.blocks.data();
  std::uint32_t* block_at = s.block_at.data();
  auto queue_a = be.template alloc<BottomTask>(n);
  auto queue_b = be.template alloc<BottomTask>(n);
  s.bottom_levels = be.template alloc<std::uint32_t>(2 * static_cast<std::size_t>(n));
  s.bottom_level_offsets.assign(1, 0u);

  // Step: the first queue holds one task per cluster, writing into the cluster's root slot.
  BottomTask* cur = queue_a.data();
  BottomTask* next = queue_b.data();
  const std::uint32_t* cb = s.cluster_begin.data();
  be.for_each(s.num_clusters, [=] HLBVH_LAMBDA(std::uint32_t c) {
    cur[c] = BottomTask{core::external_slot(c), cb[c], cb[c + 1], 0u};
  });

  const Key* codes = s.codes.data();
  std::uint32_t* ids = s.sorted.data();
  core::Aabb* boxes = s.sorted_boxes.data();
  std::uint32_t* external = s.external.data();
  std::uint32_t* levels = s.bottom_levels.data();
  std::uint8_t* parallel = s.parallel.data();
  const TreeView tv = tree_view(s);
  const ClusterRecords records = cluster_records(s);
  const std::uint32_t root_base = s.root_base;

  // Step: one queue launch per level until no task is left. A cluster finished on the first
  // level (task i is cluster i there: a block, a small task or a leaf) records what the top
  // level reads of it now, its box still in registers; bottom_bounds does the others, whose
  // first-level entry is a node id.
  std::uint32_t count = s.num_clusters;
  while (count > 0) {
    const std::uint32_t level_base = s.bottom_level_offsets.back();
    std::uint32_t* level = levels + level_base;
    const BottomTask* in = cur;
    const std::uint32_t tasks = count;
    const bool first = level_base == 0;
    // A queue chunk should hold a few thousand primitives: many per chunk when tasks are tiny,
    // one task per chunk when each is a whole block.
    const std::uint32_t grain = static_cast<std::uint32_t>(
        std::min<std::uint64_t>(256, std::max<std::uint64_t>(1, 4096ull * count / n)));
    count = be.template push_queue<BottomTask, 2>(
        count,
        [=] HLBVH_LAMBDA(std::uint32_t i) {
          core::Emit<BottomTask, 2> out;
          const BottomTask t = in[i];
          level[i] = core::kInvalid;
          if (kBlock > 0 && i + 1 < tasks && in[i + 1].end - in[i + 1].begin > kPrefetchTaskMin)
            prefetch_bottom_task(tv, codes, parallel, in[i + 1].begin, in[i + 1].end,
                                 first ? root_base + i + 1 : core::kInvalid);
          if (try_bottom_block<kBlock>(tv, codes, ids, boxes, blocks, arena, block_at, parallel, external, t.slot,
                                       t.begin, t.end, t.same_point != 0, block_max, first ? &records : nullptr, i,
                                       first ? root_base + i : core::kInvalid))
            return out;
          if (t.end - t.begin <= kSerialBottomTask) {
            build_small_bottom(tv, codes, ids, boxes, external, t.slot, t.begin, t.end, t.same_point != 0);
            if (first) records.set(i, tv.info(external[i]).box, t.end - t.begin);
            return out;
          }
          bool same_point = t.same_point != 0;
          const std::uint32_t split =
              bottom_split(codes, ids, boxes, t.begin, t.end, tv.cost.max_leaf_size, same_point);
          const std::uint32_t id = make_bottom_node(tv, external, t.slot, t.begin, t.end, split);
          if (id == core::kInvalid) {
            if (first) records.set(i, tv.leaf_box(t.begin, t.end - t.begin), t.end - t.begin);
            return out;
          }
          level[i] = id;
          parallel[id] = kLevelNode;
          const std::uint32_t flag = same_point ? 1u : 0u;
          out.push(BottomTask{core::child_slot(id, 0), t.begin, split, flag});
          out.push(BottomTask{core::child_slot(id, 1), split, t.end, flag});
          return out;
        },
        next, grain);
    s.bottom_level_offsets.push_back(level_base + tasks);
    std::swap(cur, next);
  }
}

}  // namespace hlbvh::pipeline
