// Small bottom-level ranges built bottom-up (option `bottom_merge_size`): the small top tasks'
// clustering scheme (top_small.hpp: locally-ordered clustering, PLOC, with its distance) over a
// range's primitives instead of the spatial median below it. The spatial median splits at grid planes whatever the
// primitives' sizes; merging nearest neighbours follows their boxes, and in the last few levels,
// where most nodes are, that lowers the SAH by 1-4% (docs/PERFORMANCE.md, change 57).
//
// The merges pair items that need not be neighbours in the Morton order, so the range's
// primitives are then reordered into the tree's left-to-right order: every subtree covers a
// contiguous run of sorted slots, as leaves and collapsed subtrees need. Host and device build
// the same tree from it (the block builder, bottom_block.hpp, and the one-thread tasks,
// bottom_split.hpp).
#pragma once

#include <cfloat>
#include <cmath>
#include <cstdint>
#include <type_traits>

#include "core/aabb.hpp"
#include "core/sweep_box.hpp"
#include "pipeline/top_small.hpp"
#include "pipeline/tree_view.hpp"

namespace hlbvh::pipeline {

/// The largest range that may be built by merging: the one-thread bottom tasks' size, so that a
/// device reaches every such range inside one thread (bottom_split.hpp).
inline constexpr std::uint32_t kMaxBottomMerge = 32;

/// Whether range [begin, end) is built by merging under `merge_size` (0: never).
HLBVH_HD inline bool merges(std::uint32_t merge_size, std::uint32_t begin, std::uint32_t end) {
  return end - begin >= 2 && end - begin <= merge_size;
}

/// The tree the merging made over n = end - begin primitives, after they were reordered. A
/// reference below n is the primitive at local position ref (sorted slot begin + ref); one at
/// or above n is inner node ref - n. Inner nodes are numbered in the order they were made, so a
/// node's children come before it and the root is the last (n - 2).
struct MergeTree {
  std::uint32_t n;
  std::uint32_t child[2][kMaxBottomMerge];
  std::uint32_t mid[kMaxBottomMerge];  // local position where the node's right child starts

  [[nodiscard]] HLBVH_HD std::uint32_t root() const { return n + (n - 2); }
  [[nodiscard]] HLBVH_HD bool is_prim(std::uint32_t ref) const { return ref < n; }
};

/// The items of a range's merging, their boxes halved and kept one array per axis (min and max
/// commute with halving, so a union's half extents come out exact), with the clustering's
/// distance (top_small.hpp) over the kRadius neighbours on either side: four, one SSE vector on
/// the host (eight, as the top level uses, measured within 0.1% of the SAH on the shared
/// meshes at about twice the work). Positions past the last item are padding whose own half
/// area is -inf: their distance is +inf and never wins. The host's SSE pass and the plain one
/// give the same nearest neighbours: the same IEEE operations in the same order, and the same
/// tie-break (the lowest position).
template <class Sweep>
struct BottomMergeItems {
  static constexpr std::uint32_t kRadius = 4;
  static constexpr std::uint32_t kLen = kMaxBottomMerge + kRadius;
  alignas(16) float lo[3][kLen];
  alignas(16) float hi[3][kLen];
  alignas(16) float own[kLen];  // half of the item's half area
  alignas(16) float best[kLen];
  alignas(16) std::uint32_t nearest[kLen];
  std::uint32_t ref[kMaxBottomMerge];

  HLBVH_HD void set(std::uint32_t j, const core::Aabb& b, std::uint32_t r, core::AreaScale s) {
    const float l[3] = {b.lo.x * 0.5f, b.lo.y * 0.5f, b.lo.z * 0.5f};
    const float h[3] = {b.hi.x * 0.5f, b.hi.y * 0.5f, b.hi.z * 0.5f};
    put(j, l, h, r, s);
  }
  /// Item `at` becomes the union of items i and j.
  HLBVH_HD void merge(std::uint32_t at, std::uint32_t i, std::uint32_t j, std::uint32_t r, core::AreaScale s) {
    float l[3], h[3];
    for (int a = 0; a < 3; ++a) {
      l[a] = core::min_f(lo[a][j], lo[a][i]);
      h[a] = core::max_f(hi[a][j], hi[a][i]);
    }
    put(at, l, h, r, s);
  }
  HLBVH_HD void move(std::uint32_t to, std::uint32_t from) {
    for (int a = 0; a < 3; ++a) {
      lo[a][to] = lo[a][from];
      hi[a][to] = hi[a][from];
    }
    own[to] = own[from];
    ref[to] = ref[from];
  }
  /// Pads the positions after the first n: the first time with zero boxes, later only their
  /// own half areas (what they still hold is some item's finite box).
  HLBVH_HD void open(std::uint32_t n) {
    for (int a = 0; a < 3; ++a) {
      fill_radius(lo[a] + n, 0.0f);
      fill_radius(hi[a] + n, 0.0f);
    }
    close(n);
  }
  HLBVH_HD void close(std::uint32_t n) { fill_radius(own + n, -INFINITY); }

  /// Each item's nearest among its kRadius neighbours on either side; each pair is evaluated
  /// once for both of its items, which meet their candidates in increasing position, so the
  /// strict comparisons keep the lowest on ties.
  HLBVH_HD void find_nearest(std::uint32_t n, core::AreaScale s) {
#if HLBVH_SIMD_SWEEP
    for (std::uint32_t i = 0; i < n + kRadius; i += 4) _mm_store_ps(best + i, _mm_set1_ps(FLT_MAX));
    if constexpr (std::is_same_v<Sweep, core::SimdSweep>) {
      find_nearest_sse(n, s);
      return;
    }
#else
    for (std::uint32_t i = 0; i < n + kRadius; ++i) best[i] = FLT_MAX;
#endif
    for (std::uint32_t i = 0; i + 1 < n; ++i) {
      const std::uint32_t last = i + kRadius < n - 1 ? i + kRadius : n - 1;
      for (std::uint32_t j = i + 1; j <= last; ++j) {
        // maxps(neighbour, item) keeps the item on ties, as max_f(item, neighbour) does.
        const float x = (core::max_f(hi[0][i], hi[0][j]) - core::min_f(lo[0][i], lo[0][j])) * s.inv_scale;
        const float y = (core::max_f(hi[1][i], hi[1][j]) - core::min_f(lo[1][i], lo[1][j])) * s.inv_scale;
        const float z = (core::max_f(hi[2][i], hi[2][j]) - core::min_f(lo[2][i], lo[2][j])) * s.inv_scale;
        const float d = (x * y + y * z) + z * x - (own[i] + own[j]);
        offer_pair(best, nearest, i, j, d);
      }
    }
  }

 private:
  static_assert(kLen % 4 == 0, "whole vectors of four");
  /// Sets the kRadius floats from p (one unaligned vector store on the host).
  HLBVH_HD static void fill_radius(float* p, float v) {
#if HLBVH_SIMD_SWEEP
    static_assert(kRadius == 4, "one vector");
    _mm_storeu_ps(p, _mm_set1_ps(v));
#else
    for (std::uint32_t j = 0; j < kRadius; ++j) p[j] = v;
#endif
  }
  HLBVH_HD void put(std::uint32_t j, const float (&l)[3], const float (&h)[3], std::uint32_t r, core::AreaScale s) {
    for (int a = 0; a < 3; ++a) {
      lo[a][j] = l[a];
      hi[a][j] = h[a];
    }
    const float x = (h[0] - l[0]) * s.inv_scale, y = (h[1] - l[1]) * s.inv_scale, z = (h[2] - l[2]) * s.inv_scale;
    own[j] = 0.5f * ((x * y + y * z) + z * x);
    ref[j] = r;
  }

#if HLBVH_SIMD_SWEEP
  void find_nearest_sse(std::uint32_t n, core::AreaScale s) {
    static_assert(kRadius == 4, "one vector of four neighbours");
    const __m128 scale = _mm_set1_ps(s.inv_scale);
    for (std::uint32_t i = 0; i + 1 < n; ++i) {
      const std::uint32_t j0 = i + 1;
      const simd_clustering::Probe probe =
          simd_clustering::probe(lo[0], lo[1], lo[2], hi[0], hi[1], hi[2], own, i);
      const __m128 d = simd_clustering::distances(probe, lo[0], lo[1], lo[2], hi[0], hi[1], hi[2], own, j0, scale);
      simd_clustering::update_neighbours(best, nearest, j0, d, i);
      // This item's side: the smallest distance at the lowest lane that reaches it (lanes are
      // in increasing position), taken only when strictly nearer than the left neighbours'.
      __m128 m = _mm_min_ps(d, _mm_shuffle_ps(d, d, _MM_SHUFFLE(2, 3, 0, 1)));
      m = _mm_min_ps(m, _mm_shuffle_ps(m, m, _MM_SHUFFLE(1, 0, 3, 2)));
      const int lane = __builtin_ctz(static_cast<unsigned>(_mm_movemask_ps(_mm_cmpeq_ps(d, m))));
      const float right = _mm_cvtss_f32(m);
      const bool nearer = right < best[i];
      best[i] = nearer ? right : best[i];
      nearest[i] = nearer ? j0 + static_cast<std::uint32_t>(lane) : nearest[i];
    }
  }
#endif
};

/// Builds range [begin, end) of at least two primitives by merging and reorders `ids` and
/// `boxes` there into the tree's left-to-right order. `Sweep` picks the form of the
/// nearest-neighbour pass (core::SimdSweep: SSE on the host; else plain floats: the same tree).
template <class Sweep = core::DefaultSweep>
HLBVH_HD inline void merge_range(const TreeView& tv, std::uint32_t* ids, core::Aabb* boxes, std::uint32_t begin,
                                 std::uint32_t end, MergeTree& t) {
  const std::uint32_t n0 = end - begin;
  t.n = n0;
  BottomMergeItems<Sweep> items;
  for (std::uint32_t j = 0; j < n0; ++j) items.set(j, boxes[begin + j], j, tv.scale);
  items.open(n0);
  // Step: the passes of top_small.hpp's clustering; a node records its children's references.
  std::uint32_t made = 0, n = n0;
  auto make_node = [&](std::uint32_t i, std::uint32_t j, std::uint32_t at) {
    t.child[0][made] = items.ref[i];
    t.child[1][made] = items.ref[j];
    items.merge(at, i, j, n0 + made, tv.scale);
    ++made;
  };
  while (n > 1) {
    items.find_nearest(n, tv.scale);
    n = merge_mutual_pairs(items, n, make_node);
    items.close(n);
  }

  // Step: primitives below each node, then every node's first position, parents first (the
  // reverse of the order they were made in).
  std::uint32_t count[kMaxBottomMerge] = {}, first[kMaxBottomMerge], pos[kMaxBottomMerge] = {};
  auto prims_of = [&](std::uint32_t ref) { return ref < n0 ? 1u : count[ref - n0]; };
  for (std::uint32_t k = 0; k + 1 < n0; ++k) count[k] = prims_of(t.child[0][k]) + prims_of(t.child[1][k]);
  first[n0 - 2] = 0;
  for (std::uint32_t k = n0 - 1; k-- > 0;) {
    const std::uint32_t at[2] = {first[k], first[k] + prims_of(t.child[0][k])};
    t.mid[k] = at[1];
    for (int side = 0; side < 2; ++side) {
      const std::uint32_t c = t.child[side][k];
      if (c < n0)
        pos[c] = at[side];
      else
        first[c - n0] = at[side];
    }
  }

  // Step: the primitives into that order, and the references to them renamed.
  std::uint32_t moved_ids[kMaxBottomMerge];
  core::Aabb moved_boxes[kMaxBottomMerge];
  for (std::uint32_t j = 0; j < n0; ++j) {
    moved_ids[pos[j]] = ids[begin + j];
    moved_boxes[pos[j]] = boxes[begin + j];
  }
  for (std::uint32_t j = 0; j < n0; ++j) {
    ids[begin + j] = moved_ids[j];
    boxes[begin + j] = moved_boxes[j];
  }
  for (std::uint32_t k = 0; k + 1 < n0; ++k)
    for (int side = 0; side < 2; ++side)
      if (t.child[side][k] < n0) t.child[side][k] = pos[t.child[side][k]];
}

}  // namespace hlbvh::pipeline
