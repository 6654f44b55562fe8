// Stage 8, finalize: the depth-first layout, top-down level by level (on the CPU the top
// level's upper nodes by a walk of their own, walk_top_tree). Every node learns its output
// index and its first primitive slot from its parent; subtree sizes and primitive counts (from
// the bounds stage) give the children theirs. The layout depends only on the tree, never on
// the order in which work queues were filled, so the bytes are the same on every run.
#pragma once

#include <algorithm>
#include <cstdint>
#include <cstring>
#include <tuple>

#include "hlbvh/node.hpp"
#include "core/prefetch.hpp"
#include "pipeline/bounds.hpp"
#include "pipeline/build_state.hpp"
#include "pipeline/bottom_block.hpp"
#include "pipeline/bottom_split.hpp"
#include "pipeline/top_small.hpp"

#if defined(__SSE2__) && !defined(__CUDA_ARCH__)
#include <emmintrin.h>
#define HLBVH_SIMD_REBASE 1
#endif

// The walk's steps (LayoutView::visit, assign) inlined into its loops whatever else the
// translation unit holds: GCC's limit on a unit's growth once left them out of line when other
// stages' code grew (the robot's finalize +1.2M instructions).
#if defined(__GNUC__) && !defined(__CUDACC__)
#define HLBVH_WALK_STEP __attribute__((always_inline))
#else
#define HLBVH_WALK_STEP
#endif

namespace hlbvh::pipeline {

/// The place's dfs of a node inside a collapsed subtree whose root wrote everything.
inline constexpr std::uint32_t kSkip = 0xfffffffeu;

struct LayoutView {
  TreeView tree;
  NodePlace* place;              // dfs: kInvalid inside a collapsed subtree
  Node* out;
  std::uint32_t* prims;
  const std::uint32_t* sorted;   // compact primitive of each sorted slot
  const std::uint32_t* orig;     // input index of each compact primitive (null: identity)
  const std::uint8_t* parallel;  // kLevelNode, kSerialNode or kBlockRoot (bottom_block.hpp)
  const Node* blocks;            // depth-first blocks of the bottom tasks, if the backend makes them
  const std::uint32_t* block_at; // where in `blocks` each block's root lies, by its node id

  HLBVH_HD static Node make_node(const core::Aabb& b, std::uint32_t a, std::uint32_t w) {
    return Node{{b.lo.x, b.lo.y, b.lo.z}, {b.hi.x, b.hi.y, b.hi.z}, a, w};
  }
  /// out[dfs] = node. On the host a streaming store: the walk writes single nodes all over the
  /// output, and a plain store first reads each line (finalize 9-14% faster on the robot and
  /// samurai, docs/PERFORMANCE.md change 88). Every task that walks ends with an sfence
  /// (fence_streams), as copy_blocks' do, so that its nodes are visible when it is done.
  HLBVH_HD void put(std::uint32_t dfs, const Node& nd) const {
#if HLBVH_SIMD_REBASE
    if ((reinterpret_cast<std::uintptr_t>(out) & 15) == 0) {
      const auto* src = reinterpret_cast<const __m128i*>(&nd);
      auto* to = reinterpret_cast<__m128i*>(out + dfs);
      _mm_stream_si128(to, _mm_loadu_si128(src));
      _mm_stream_si128(to + 1, _mm_loadu_si128(src + 1));
      return;
    }
#endif
    out[dfs] = nd;
  }
  /// Orders this thread's streaming stores before what follows (host; nothing on a device).
  HLBVH_HD static void fence_streams() {
#if HLBVH_SIMD_REBASE
    _mm_sfence();
#endif
  }
  HLBVH_HD std::uint32_t size_of(std::uint32_t ref) const {
    return core::is_leaf_ref(ref) ? 1u : tree.node_sub[ref].size;
  }
  HLBVH_HD std::uint32_t prims_of(std::uint32_t ref) const {
    return core::is_leaf_ref(ref) ? tree.leaf_count[core::ref_index(ref)] : tree.node_sub[ref].prims;
  }

  /// The primitive order of sorted slots [first, first + count), from output slot `offset`.
  HLBVH_HD void write_prims(std::uint32_t first, std::uint32_t count, std::uint32_t offset) const {
    if (!orig) {  // nothing excluded: compact and input indices agree
#if !HLBVH_DEVICE_CODE
      // The host's memcpy: a leaf or a block's few dozen bytes in two or four overlapping
      // moves, where the loop (not widened for counts this small) took 8 instructions a slot.
      std::memcpy(prims + offset, sorted + first, count * sizeof(std::uint32_t));
#else
      for (std::uint32_t k = 0; k < count; ++k) prims[offset + k] = sorted[first + k];
#endif
      return;
    }
    for (std::uint32_t k = 0; k < count; ++k) prims[offset + k] = orig[sorted[first + k]];
  }

  /// Gives a child its place. Leaves are written at once, primitives included; blocks after the
  /// walk (copy_blocks).
  HLBVH_WALK_STEP HLBVH_HD void assign(std::uint32_t ref, std::uint32_t dfs, std::uint32_t offset) const {
    if (!core::is_leaf_ref(ref)) {
      place[ref] = {dfs, offset};
      return;
    }
    const std::uint32_t first = core::ref_index(ref);
    const std::uint32_t count = tree.leaf_count[first];
    write_prims(first, count, offset);
    if (dfs != core::kInvalid) put(dfs, make_node(tree.leaf_box(first, count), offset, kLeafFlag | count));
  }

  /// Marks what lies below a node that wrote all of its primitives itself: nothing to do there
  /// (a block root so marked is not copied).
  HLBVH_HD void skip(std::uint32_t ref) const {
    if (!core::is_leaf_ref(ref)) place[ref] = {kSkip, 0u};  // whole: visit() loads both words
  }

  /// Writes an inner node (as a leaf if collapsed) and places its children. Returns false when
  /// nothing below needs a visit: a collapsed subtree over one sorted range writes its primitives
  /// at once, so its inside (most of the nodes the emission made) is never walked.
  HLBVH_WALK_STEP HLBVH_HD bool visit(std::uint32_t id) const {
    if (parallel[id] == kBlockRoot) return false;  // copied whole after the walk
    const NodePlace pl = place[id];
    const std::uint32_t dfs = pl.dfs, offset = pl.offset;
    const std::uint32_t l = tree.children[2 * id], r = tree.children[2 * id + 1];
    if (dfs == kSkip) {
      skip(l);
      skip(r);
      return false;
    }
    const core::Subtree sub = tree.node_sub[id];
    const bool visible = dfs != core::kInvalid;
    const bool collapsed = sub.size == 1;
    if (collapsed && sub.first != core::kNotContiguous) {
      if (visible) put(dfs, make_node(tree.node_box[id], offset, kLeafFlag | sub.prims));
      write_prims(sub.first, sub.prims, offset);
      skip(l);
      skip(r);
      return false;
    }
    const LeftChild left = tree.is_top(id) ? tree.top_left[id - tree.top_base] : LeftChild{size_of(l), prims_of(l)};
    const std::uint32_t ldfs = visible && !collapsed ? dfs + 1 : core::kInvalid;
    const std::uint32_t rdfs = visible && !collapsed ? dfs + 1 + left.size : core::kInvalid;
    if (visible)
      put(dfs, collapsed ? make_node(tree.node_box[id], offset, kLeafFlag | sub.prims)
                         : make_node(tree.node_box[id], ldfs, rdfs));
    assign(l, ldfs, offset);
    assign(r, rdfs, offset + left.prims);
    return true;
  }

  /// Copies a block to its place, output node `dfs` and first slot `offset`. Its inner nodes
  /// store how far below the block's end their children are, and the root lies sub.size below
  /// it (bottom_block.hpp); leaves' first slots are relative to the root's first slot.
  HLBVH_HD void copy_block(std::uint32_t id, std::uint32_t dfs, std::uint32_t offset) const {
    const core::Subtree sub = tree.node_sub[id];
    write_prims(sub.first, sub.prims, offset);
    if (dfs == core::kInvalid) return;  // inside a collapsed top-level subtree: primitives only
    const Node* src = blocks + block_at[id];
    rebase_block_nodes(src, out + dfs, sub.size, dfs + sub.size, offset);
  }

  /// Copies `count` block nodes to `dst`: an inner node's children go to `shift` less their
  /// distances, a leaf's first slot moves by `offset`.
  HLBVH_HD static void rebase_block_nodes(const Node* src, Node* dst, std::uint32_t count, std::uint32_t shift,
                                          std::uint32_t offset) {
#if HLBVH_SIMD_REBASE
    // Without a branch on the leaf flag: leaves and inner nodes alternate in depth-first order,
    // so such a branch mispredicts about every other node. A node's second 16 bytes are
    // (hi.y, hi.z, a, b); the flag is b's sign.
    const __m128i shift_v = _mm_set1_epi32(static_cast<int>(shift));
    const __m128i offset_v = _mm_setr_epi32(0, 0, static_cast<int>(offset), 0);
    const __m128i link_lanes = _mm_setr_epi32(0, 0, -1, -1);
    const auto* in = reinterpret_cast<const __m128i*>(src);
    auto* to = reinterpret_cast<__m128i*>(dst);
    // The build never reads these lines again: streaming stores spare the read of each
    // destination line that a plain store would first make (copy_blocks fences them). They need
    // 16-byte alignment, which the pooled output has (nodes are 32 bytes).
    const bool stream = (reinterpret_cast<std::uintptr_t>(dst) & 15) == 0;
    for (std::uint32_t j = 0; j < count; ++j) {
      const __m128i first = _mm_loadu_si128(in + 2 * j);
      const __m128i second = _mm_loadu_si128(in + 2 * j + 1);
      const __m128i leaf = _mm_srai_epi32(_mm_shuffle_epi32(second, _MM_SHUFFLE(3, 3, 3, 3)), 31);
      const __m128i as_leaf = _mm_add_epi32(second, offset_v);
      const __m128i as_inner = _mm_sub_epi32(shift_v, second);
      const __m128i links = _mm_or_si128(_mm_and_si128(leaf, as_leaf), _mm_andnot_si128(leaf, as_inner));
      const __m128i rebased = _mm_or_si128(_mm_and_si128(link_lanes, links), _mm_andnot_si128(link_lanes, second));
      if (stream) {
        _mm_stream_si128(to + 2 * j, first);
        _mm_stream_si128(to + 2 * j + 1, rebased);
      } else {
        _mm_storeu_si128(to + 2 * j, first);
        _mm_storeu_si128(to + 2 * j + 1, rebased);
      }
    }
#else
    for (std::uint32_t j = 0; j < count; ++j) {
      Node nd = src[j];
      if (is_leaf(nd)) {
        nd.a += offset;
      } else {
        nd.a = shift - nd.a;
        nd.b = shift - nd.b;
      }
      dst[j] = nd;
    }
#endif
  }

  /// Visits the nodes below `id` that no level pass visits (those built in one thread), in
  /// this thread. kStack bounds the pending nodes: twice the largest subtree one thread builds.
  template <int kStack>
  HLBVH_HD void visit_serial_children(std::uint32_t id) const {
    std::uint32_t stack[kStack];
    int sp = 0;
    for (int side = 1; side >= 0; --side) {
      const std::uint32_t c = tree.children[2 * id + side];
      if (!core::is_leaf_ref(c) && parallel[c] != kLevelNode) stack[sp++] = c;
    }
    while (sp > 0) {
      const std::uint32_t x = stack[--sp];
      // Below a skipped bottom node everything is serial and skipped too; below a top node there
      // may be level-pass nodes that must learn they are skipped, so the walk goes on.
      if (!visit(x) && !tree.is_top(x)) continue;
      for (int side = 1; side >= 0; --side) {
        const std::uint32_t c = tree.children[2 * x + side];
        if (!core::is_leaf_ref(c) && parallel[c] != kLevelNode) stack[sp++] = c;
      }
    }
  }
};

/// The stack a walk over one thread's subtree needs on backend B (top_block.hpp, top_small.hpp,
/// bottom_split.hpp: their depth is at most their size).
template <class B>
constexpr int serial_walk_stack() {
  return 2 * static_cast<int>((B::kTopBlockMax > kSmallTopTask ? B::kTopBlockMax : kSmallTopTask) + kSerialBottomTask);
}

/// Copies every block to the place the walk gave its root, in the order of the root ids (in
/// which each thread built its blocks one below the other), a chunk of node ids at a time:
/// the chunk's block roots are listed first, so
/// that each block's record and source are fetched a few blocks ahead (a block is a handful of
/// cache lines, and its record and lines are otherwise dependent misses); the destination takes
/// streaming stores. Host only: the backends that make blocks are CPU ones. Block roots lie
/// among the bottom node ids [0, root_base), sparse, and the clusters' own [root_base,
/// top_base), nearly every one a root: their chunks are smaller, to spread the copies.
template <class B>
void copy_blocks(B& be, const LayoutView& lv, const std::uint8_t* parallel, std::uint32_t root_base) {
  constexpr std::uint32_t kChunk = 4096;      // sparse ids
  constexpr std::uint32_t kRootChunk = 1024;  // dense ids
  constexpr std::uint32_t kAhead = 4;  // blocks between a prefetch and the copy
  const std::uint32_t top_base = lv.tree.top_base;
  const std::uint32_t sparse_chunks = (root_base + kChunk - 1) / kChunk;
  const std::uint32_t root_chunks = (top_base - root_base + kRootChunk - 1) / kRootChunk;
  auto prefetch_block = [&lv](std::uint32_t id) {
    const std::uint32_t dfs = lv.place[id].dfs;
    if (dfs == kSkip || dfs == core::kInvalid) return;
    core::prefetch(lv.tree.node_sub + id);  // the copy's record
    const Node* src = lv.blocks + lv.block_at[id];
    // 2 nodes a line; the destination is written by streaming stores, which need no fetch.
    // Always 8 lines, whatever the block's size: the loop's exit on the size mispredicted
    // about once a block, and the lines past a small block's end hold the blocks its thread
    // built before it, which the copies in root order have just read (docs/PERFORMANCE.md,
    // change 105). GCC unrolls the constant count whole.
    for (std::uint32_t j = 0; j < 16; j += 2) core::prefetch(src + j);
  };
  be.for_each(sparse_chunks + root_chunks, [=](std::uint32_t c) {
    std::uint32_t roots[kChunk];
    std::uint32_t nr = 0;
    const bool sparse = c < sparse_chunks;
    std::uint32_t id = sparse ? c * kChunk : root_base + (c - sparse_chunks) * kRootChunk;
    const std::uint32_t end = sparse ? std::min(root_base, id + kChunk) : std::min(top_base, id + kRootChunk);
#if HLBVH_SIMD_REBASE
    // Sixteen flags at a time: most ids are not block roots.
    for (; id + 16 <= end; id += 16) {
      const __m128i flags = _mm_loadu_si128(reinterpret_cast<const __m128i*>(parallel + id));
      auto mask = static_cast<std::uint32_t>(_mm_movemask_epi8(_mm_cmpeq_epi8(flags, _mm_set1_epi8(kBlockRoot))));
      for (; mask != 0; mask &= mask - 1) roots[nr++] = id + static_cast<std::uint32_t>(__builtin_ctz(mask));
    }
#endif
    for (; id < end; ++id)
      if (parallel[id] == kBlockRoot) roots[nr++] = id;
    for (std::uint32_t k = 0; k < nr; ++k) {
      if (k + 2 * kAhead < nr) {
        core::prefetch(lv.tree.node_sub + roots[k + 2 * kAhead]);
        core::prefetch(lv.place + roots[k + 2 * kAhead]);
      }
      if (k + kAhead < nr) prefetch_block(roots[k + kAhead]);
      const NodePlace pl = lv.place[roots[k]];
      if (pl.dfs != kSkip) lv.copy_block(roots[k], pl.dfs, pl.offset);
    }
    LayoutView::fence_streams();  // the streaming stores are weakly ordered: visible before the task ends
  }, 1);
}

/// `grain`: level nodes per parallel task; an item may visit a whole subtree built in one
/// thread (and copy its blocks), so levels with few but heavy items (the top's) pass 1.
template <class B>
void visit_levels_top_down(B& be, const LayoutView& lv, const std::uint32_t* levels,
                           const std::vector<std::uint32_t>& offsets, std::uint32_t grain) {
  for (std::size_t l = 0; l + 1 < offsets.size(); ++l) {
    const std::uint32_t* level = levels + offsets[l];
    be.for_each(offsets[l + 1] - offsets[l], [=] HLBVH_LAMBDA(std::uint32_t i) {
      const std::uint32_t id = level[i];
      if (id == core::kInvalid) return;
      if (lv.visit(id) || lv.tree.is_top(id)) lv.template visit_serial_children<serial_walk_stack<B>()>(id);
      LayoutView::fence_streams();
    }, grain);
  }
}

/// The top nodes that TopTreeBuilder flagged kLevelNode, from `id` (one of them, placed) down,
/// on backends that build the top that way: each visited, then the one-thread subtrees below
/// it; of two such children the smaller goes to a parallel task and the walk goes on with the
/// larger (a walk at most log2 deep, with no parallel region per depth).
template <class B>
void walk_top_tree(const LayoutView& lv, std::uint32_t id) {
  typename B::TaskGroup smaller;  // should a visit throw, its destructor cancels and waits
  for (;;) {
    if (lv.visit(id) || lv.tree.is_top(id)) lv.template visit_serial_children<serial_walk_stack<B>()>(id);
    std::uint32_t next[2];
    int k = 0;
    for (int side = 0; side < 2; ++side) {
      const std::uint32_t c = lv.tree.children[2 * id + side];
      if (lv.tree.is_top(c) && lv.parallel[c] == kLevelNode) next[k++] = c;
    }
    if (k == 0) break;
    if (k == 2) {
      const bool first_smaller = lv.tree.node_sub[next[0]].size <= lv.tree.node_sub[next[1]].size;
      smaller.run([&lv, c = next[first_smaller ? 0 : 1]] { walk_top_tree<B>(lv, c); });
      next[0] = next[first_smaller ? 1 : 0];
    }
    id = next[0];
  }
  smaller.wait();
  LayoutView::fence_streams();
}

template <class B, class Key>
void finalize(B& be, BuildState<B, Key>& s) {
  const std::uint32_t root = s.root;
  s.out_node_count = core::is_leaf_ref(root) ? 1u : be.read(s.node_sub.data() + root).size;
  Node* out_nodes = nullptr;
  std::uint32_t* out_prims = nullptr;
  if (s.output_memory) {
    std::tie(out_nodes, out_prims) = s.output_memory(s.out_node_count, s.n);
  } else {
    s.out_nodes = be.template alloc<Node>(s.out_node_count);
    s.out_prims = be.template alloc<std::uint32_t>(s.n);
    out_nodes = s.out_nodes.data();
    out_prims = s.out_prims.data();
  }
  s.node_place = be.template alloc<NodePlace>(s.node_capacity);
  const LayoutView lv{tree_view(s), s.node_place.data(), out_nodes,
                      out_prims, s.sorted.data(), s.orig.data(), s.parallel.data(), s.blocks.data(),
                      s.block_at.data()};

  // Step: the root is output node 0 and starts at slot 0; if one thread built it, that thread's
  // subtree is visited here.
  const bool serial_root = !core::is_leaf_ref(root) && be.read(s.parallel.data() + root) != kLevelNode;
  be.for_each(1, [=] HLBVH_LAMBDA(std::uint32_t) {
    lv.assign(root, 0u, 0u);
    if (serial_root && (lv.visit(root) || lv.tree.is_top(root)))
      lv.template visit_serial_children<serial_walk_stack<B>()>(root);
    LayoutView::fence_streams();
  });
  // Step: the top level, then the bottom level, each from its first level down.
  if constexpr (B::kTopBlockMax > 0) {
    if (!serial_root && !core::is_leaf_ref(root)) walk_top_tree<B>(lv, root);
  } else {
    visit_levels_top_down(be, lv, s.top_levels.data(), s.top_level_offsets, 1);
  }
  visit_levels_top_down(be, lv, s.bottom_levels.data(), s.bottom_level_offsets, 16);
  // Step: the blocks (backends that make them: the CPU).
  if constexpr (B::kBottomBlock > 0) copy_blocks(be, lv, s.parallel.data(), s.root_base);
}

}  // namespace hlbvh::pipeline
