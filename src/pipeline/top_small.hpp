// A top-level task small enough for one thread: its whole subtree built serially, in the spirit
// of the seed's small tasks finished inside one block.
#pragma once

#include <cfloat>
#include <cmath>
#include <cstdint>

#include "core/cpu_features.hpp"
#include "core/prefetch.hpp"
#include "core/refs.hpp"
#include "core/sah_bins.hpp"
#include "core/sweep_box.hpp"
#include "pipeline/top_rotate.hpp"
#include "pipeline/tree_view.hpp"

#if HLBVH_SIMD_SWEEP
#include <emmintrin.h>
#if HLBVH_CPU_FEATURES
#define HLBVH_AVX_CLUSTERING 1  // AVX forms, where the CPU has it: backend/cpu/clustering_avx.cpp
#endif
#endif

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
  const core::Vec3* cluster_centroid;
  const std::uint32_t* cluster_prims;
  std::uint32_t* external;           // cluster roots [0, C), tree root at C
  int bins;

  HLBVH_HD void link(std::uint32_t slot, std::uint32_t ref) const {
    core::store_ref(slot, ref, tree.children, external);
  }
  /// The node over positions [begin, end) that splits at m.
  HLBVH_HD std::uint32_t node_id(std::uint32_t m) const { return tree.top_base + m - 1; }
};

/// Neighbours on each side, in the task's order, among which a small task's item looks for the
/// one to merge with.
inline constexpr std::uint32_t kTopMergeRadius = 8;

/// A nearest-neighbour pass's pair (i, j) at distance d, offered to both items: each keeps it
/// only when strictly nearer than its best so far, so meeting candidates in increasing position
/// keeps the lowest on ties (the plain passes here and in bottom_merge.hpp).
HLBVH_HD inline void offer_pair(float* best, std::uint32_t* nearest, std::uint32_t i, std::uint32_t j, float d) {
  if (d < best[i]) {
    best[i] = d;
    nearest[i] = j;
  }
  if (d < best[j]) {
    best[j] = d;
    nearest[j] = i;
  }
}

/// The items of a small task's clustering and its nearest-neighbour pass, in plain box form
/// (any device). Each pair is evaluated once for both of its items; an item meets its candidates
/// in increasing position, so the strict comparison keeps the lowest on ties.
template <class Sweep>
struct SmallTopItems {
  using Box = typename Sweep::Box;
  Box box[kSmallTopTask];
  float own[kSmallTopTask];  // half of the item's half area: a distance subtracts both items'
  std::uint32_t ref[kSmallTopTask];
  std::uint32_t nearest[kSmallTopTask];

  HLBVH_HD void set(std::uint32_t j, const Box& b, std::uint32_t r, core::AreaScale s) {
    box[j] = b;
    own[j] = 0.5f * Sweep::area(b, s);
    ref[j] = r;
  }
  HLBVH_HD void move(std::uint32_t to, std::uint32_t from) {
    box[to] = box[from];
    own[to] = own[from];
    ref[to] = ref[from];
  }
  HLBVH_HD void close(std::uint32_t) {}
  HLBVH_HD void find_nearest(std::uint32_t n, core::AreaScale s) {
    float best[kSmallTopTask];
    for (std::uint32_t i = 0; i < n; ++i) best[i] = FLT_MAX;
    for (std::uint32_t i = 0; i + 1 < n; ++i) {
      const std::uint32_t last = i + kTopMergeRadius < n - 1 ? i + kTopMergeRadius : n - 1;
      for (std::uint32_t j = i + 1; j <= last; ++j) {
        // The sum of the own halves commutes: the same distance from either side.
        const float d = Sweep::area(Sweep::merge(box[i], box[j]), s) - (own[i] + own[j]);
        offer_pair(best, nearest, i, j, d);
      }
    }
  }
};

#if HLBVH_SIMD_SWEEP
/// The host's SSE form of a nearest-neighbour pass over items kept one array per axis of
/// halved coordinates (the small top tasks' items below, bottom_merge.hpp's): an item broadcast once, then
/// its distances to four neighbours at a time, and the neighbours' side updated without a branch.
namespace simd_clustering {

struct Probe {
  __m128 lx, ly, lz, hx, hy, hz, own;
};

inline Probe probe(const float* lo0, const float* lo1, const float* lo2, const float* hi0, const float* hi1,
                   const float* hi2, const float* own, std::uint32_t i) {
  return {_mm_set1_ps(lo0[i]), _mm_set1_ps(lo1[i]), _mm_set1_ps(lo2[i]), _mm_set1_ps(hi0[i]),
          _mm_set1_ps(hi1[i]), _mm_set1_ps(hi2[i]), _mm_set1_ps(own[i])};
}

/// The distances (the union's half area less both own halves) from the probed item to items
/// j0 .. j0 + 3; min and max take the neighbour first, as the plain forms do.
inline __m128 distances(const Probe& p, const float* lo0, const float* lo1, const float* lo2, const float* hi0,
                        const float* hi1, const float* hi2, const float* own, std::uint32_t j0, __m128 scale) {
  const __m128 ex = _mm_mul_ps(_mm_sub_ps(_mm_max_ps(_mm_loadu_ps(hi0 + j0), p.hx), _mm_min_ps(_mm_loadu_ps(lo0 + j0), p.lx)), scale);
  const __m128 ey = _mm_mul_ps(_mm_sub_ps(_mm_max_ps(_mm_loadu_ps(hi1 + j0), p.hy), _mm_min_ps(_mm_loadu_ps(lo1 + j0), p.ly)), scale);
  const __m128 ez = _mm_mul_ps(_mm_sub_ps(_mm_max_ps(_mm_loadu_ps(hi2 + j0), p.hz), _mm_min_ps(_mm_loadu_ps(lo2 + j0), p.lz)), scale);
  const __m128 area = _mm_add_ps(_mm_add_ps(_mm_mul_ps(ex, ey), _mm_mul_ps(ey, ez)), _mm_mul_ps(ez, ex));
  return _mm_sub_ps(area, _mm_add_ps(p.own, _mm_loadu_ps(own + j0)));
}

/// The neighbours' side: item i becomes the nearest of each of items j0 .. j0 + 3 that it is
/// strictly nearer to than its best so far.
inline void update_neighbours(float* best, std::uint32_t* nearest, std::uint32_t j0, __m128 d, std::uint32_t i) {
  const __m128 bj = _mm_loadu_ps(best + j0);
  const __m128 win = _mm_cmplt_ps(d, bj);
  _mm_storeu_ps(best + j0, _mm_or_ps(_mm_and_ps(win, d), _mm_andnot_ps(win, bj)));
  const __m128i wi = _mm_castps_si128(win);
  const __m128i vi = _mm_set1_epi32(static_cast<std::int32_t>(i));
  const __m128i nj = _mm_loadu_si128(reinterpret_cast<const __m128i*>(nearest + j0));
  _mm_storeu_si128(reinterpret_cast<__m128i*>(nearest + j0), _mm_or_si128(_mm_and_si128(wi, vi), _mm_andnot_si128(wi, nj)));
}

/// The item's own side: its best becomes `right`, at position `right_at`, only when strictly
/// nearer (the left neighbours it was found among lie lower still). By masks: as a
/// conditional, GCC made it a branch that mispredicted about twice a cluster (cachegrind on
/// the robot; docs/PERFORMANCE.md, change 104).
inline void keep_if_nearer(float* best, std::uint32_t* nearest, std::uint32_t i, __m128 right,
                           std::uint32_t right_at) {
  const __m128 b = _mm_load_ss(best + i);
  const __m128 win = _mm_cmplt_ss(right, b);
  _mm_store_ss(best + i, _mm_or_ps(_mm_and_ps(win, right), _mm_andnot_ps(win, b)));
  const __m128i w = _mm_castps_si128(win);
  const __m128i at = _mm_cvtsi32_si128(static_cast<std::int32_t>(right_at));
  const __m128i was = _mm_cvtsi32_si128(static_cast<std::int32_t>(nearest[i]));
  nearest[i] = static_cast<std::uint32_t>(_mm_cvtsi128_si32(_mm_or_si128(_mm_and_si128(w, at), _mm_andnot_si128(w, was))));
}

#if HLBVH_AVX_CLUSTERING
/// The arrays of a small top task's items that its nearest-neighbour pass reads and writes
/// (SmallTopItems<SimdSweep> below), kTopMergeRadius entries of padding after the items.
struct WideItems {
  const float* lo[3];
  const float* hi[3];
  const float* own;
  float* best;
  std::uint32_t* nearest;
};
/// The pass over n items in 8-wide vectors (backend/cpu/clustering_avx.cpp): the SSE pass's
/// results bit for bit, emit_top 4-5% faster on the robot and the bunny.
void find_nearest_wide(const WideItems& items, std::uint32_t n, float inv_scale);
/// A top task's binning of positions begin, begin + stride, ... below end (bin_positions in
/// top_block.hpp) with each bin's box as (-lo, hi) in one AVX register: the same bins.
void bin_wide(const std::uint32_t* perm, const core::Aabb* cluster_box, const std::uint32_t* cluster_prims,
              std::uint32_t begin, std::uint32_t end, std::uint32_t stride, const core::BinFrame& frame,
              core::Bin* bins);
#endif

}  // namespace simd_clustering

/// The host's form: the pass evaluates an item against its kTopMergeRadius right neighbours in
/// two SSE vectors of four, from halved coordinates kept one array per axis (min and max commute
/// with halving, so hi/2 - lo/2 of the union is exactly the plain form's), branch-free for the
/// neighbours' side. Positions past the last item are padding whose own half is -inf: their
/// distance is +inf and never wins.
template <>
struct SmallTopItems<core::SimdSweep> {
  using Box = core::SimdSweep::Box;
  static constexpr std::uint32_t kPad = kTopMergeRadius;
  static constexpr std::uint32_t kLen = kSmallTopTask + kPad;
  static_assert(kTopMergeRadius == 8, "the pass is written for two vectors of four neighbours");
  Box box[kSmallTopTask];
  alignas(16) float lo[3][kLen];
  alignas(16) float hi[3][kLen];
  alignas(16) float own[kLen];
  alignas(16) float best[kLen];
  alignas(16) std::uint32_t nearest[kLen];
  std::uint32_t ref[kSmallTopTask];

  void set(std::uint32_t j, const Box& b, std::uint32_t r, core::AreaScale s) {
    box[j] = b;
    alignas(16) float l[4], h[4];
    _mm_store_ps(l, _mm_mul_ps(b.lo, _mm_set1_ps(0.5f)));
    _mm_store_ps(h, _mm_mul_ps(b.hi, _mm_set1_ps(0.5f)));
    for (int a = 0; a < 3; ++a) {
      lo[a][j] = l[a];
      hi[a][j] = h[a];
    }
    own[j] = 0.5f * core::SimdSweep::area(b, s);
    ref[j] = r;
  }
  void move(std::uint32_t to, std::uint32_t from) {
    box[to] = box[from];
    for (int a = 0; a < 3; ++a) {
      lo[a][to] = lo[a][from];
      hi[a][to] = hi[a][from];
    }
    own[to] = own[from];
    ref[to] = ref[from];
  }
  /// Pads the positions after the first n.
  void close(std::uint32_t n) {
    for (std::uint32_t j = n; j < n + kPad; ++j) {
      for (int a = 0; a < 3; ++a) lo[a][j] = hi[a][j] = 0.0f;
      own[j] = -INFINITY;
    }
  }
  /// The pass in AVX where the CPU has it (the same results), else in SSE.
  void find_nearest(std::uint32_t n, core::AreaScale s) {
#if HLBVH_AVX_CLUSTERING
    if (core::cpu_has_avx()) {
      simd_clustering::find_nearest_wide({{lo[0], lo[1], lo[2]}, {hi[0], hi[1], hi[2]}, own, best, nearest}, n,
                                         s.inv_scale);
      return;
    }
#endif
    find_nearest_sse(n, s);
  }
  void find_nearest_sse(std::uint32_t n, core::AreaScale s) {
    for (std::uint32_t i = 0; i < n + kPad; ++i) best[i] = FLT_MAX;
    const __m128 scale = _mm_set1_ps(s.inv_scale);
    for (std::uint32_t i = 0; i + 1 < n; ++i) {
      const simd_clustering::Probe probe =
          simd_clustering::probe(lo[0], lo[1], lo[2], hi[0], hi[1], hi[2], own, i);
      __m128 dmin = _mm_set1_ps(INFINITY);
      __m128i jmin = _mm_setzero_si128();
      for (std::uint32_t j0 = i + 1; j0 < i + 1 + kPad; j0 += 4) {
        const __m128 d = simd_clustering::distances(probe, lo[0], lo[1], lo[2], hi[0], hi[1], hi[2], own, j0, scale);
        simd_clustering::update_neighbours(best, nearest, j0, d, i);
        // This item's side, lane by lane: the second vector's neighbours lie further, so it
        // replaces a lane only when strictly nearer.
        const __m128 closer = _mm_cmplt_ps(d, dmin);
        const __m128i ci = _mm_castps_si128(closer);
        const __m128i jv = _mm_add_epi32(_mm_set1_epi32(static_cast<std::int32_t>(j0)), _mm_setr_epi32(0, 1, 2, 3));
        dmin = _mm_or_ps(_mm_and_ps(closer, d), _mm_andnot_ps(closer, dmin));
        jmin = _mm_or_si128(_mm_and_si128(ci, jv), _mm_andnot_si128(ci, jmin));
      }
      // Across the lanes, without branches (which side and which lane wins is a coin toss):
      // the smallest distance, at the lowest position among the lanes that reach it. It
      // replaces the best of the left neighbours (found earlier, in best[i]) only when strictly
      // nearer: those lie lower still. An item always has a right neighbour here, so the
      // smallest distance is finite.
      __m128 m = _mm_min_ps(dmin, _mm_shuffle_ps(dmin, dmin, _MM_SHUFFLE(2, 3, 0, 1)));
      m = _mm_min_ps(m, _mm_shuffle_ps(m, m, _MM_SHUFFLE(1, 0, 3, 2)));
      const __m128i at_min = _mm_castps_si128(_mm_cmpeq_ps(dmin, m));
      __m128i p = _mm_or_si128(_mm_and_si128(at_min, jmin), _mm_andnot_si128(at_min, _mm_set1_epi32(0x7fffffff)));
      p = lane_min(p, _mm_shuffle_epi32(p, _MM_SHUFFLE(2, 3, 0, 1)));
      p = lane_min(p, _mm_shuffle_epi32(p, _MM_SHUFFLE(1, 0, 3, 2)));
      simd_clustering::keep_if_nearer(best, nearest, i, m, static_cast<std::uint32_t>(_mm_cvtsi128_si32(p)));
    }
  }

 private:
  /// Lane-wise minimum of positions (below 2^31, so signed compares order them).
  static __m128i lane_min(__m128i a, __m128i b) {
    const __m128i less = _mm_cmplt_epi32(b, a);
    return _mm_or_si128(_mm_and_si128(less, b), _mm_andnot_si128(less, a));
  }
};
#endif

/// One pass's merges of a clustering whose items know their nearest neighbours: each mutual
/// pair becomes a node, make_node(i, j, at), at the lower position `at`, and the other items
/// close up in place (the write position never passes the read one, and a pair's upper item is
/// read before then). Returns how many items are left.
template <class Items, class MakeNode>
HLBVH_HD inline std::uint32_t merge_mutual_pairs(Items& items, std::uint32_t n, MakeNode&& make_node) {
  std::uint32_t w = 0;
  for (std::uint32_t i = 0; i < n; ++i) {
    const std::uint32_t j = items.nearest[i];
    if (items.nearest[j] == i) {
      if (j < i) continue;
      make_node(i, j, w);
    } else if (w != i) {
      items.move(w, i);
    }
    ++w;
  }
  if (w == n) {
    // Unreachable while distances are finite (the closest pair is mutual); should a box ever
    // break that, the first two merge, so the clustering still ends.
    make_node(0, 1, 0);
    for (std::uint32_t i = 2; i < n; ++i) items.move(i - 1, i);
    w = n - 1;
  }
  return w;
}

/// The whole subtree of a small task in one thread, by locally-ordered clustering (PLOC, Meister
/// and Bittner 2018) of its clusters, which arrive in Morton order (the level passes partition
/// stably): every pass, each item finds the nearest of the kTopMergeRadius items on either side,
/// mutual nearest pairs merge into a node at the lower position, and the survivors close up in
/// order. Nearest means the smallest growth of the union's half area over the mean of the two
/// half areas (plain PLOC takes the union's area; this form measured 1-3% lower SAH on most
/// scenes, docs/PERFORMANCE.md change 49). Ties go to the lower position, a total order on the
/// pairs, so the closest pair of a pass is mutual and every pass merges. At this size merging
/// bottom-up costs less SAH than the top-down sweep's greedy cuts did on most scenes (ibid.),
/// and fewer instructions. `Sweep` does the box arithmetic (core/sweep_box.hpp: SSE on the
/// host, plain floats on a device; the same tree).
template <class Sweep = core::DefaultSweep>
HLBVH_HD inline void build_small_top(const TopView& v, std::uint32_t slot, std::uint32_t begin,
                                     std::uint32_t end) {
  using Box = typename Sweep::Box;
  std::uint32_t n = end - begin;
  if (n == 1) {
    v.link(slot, v.external[v.perm[begin]]);
    return;
  }
  SmallTopItems<Sweep> items;
  for (std::uint32_t j = 0; j < n; ++j) {
    const std::uint32_t c = v.perm[begin + j];
    const std::uint32_t ref = v.external[c];
#if !HLBVH_DEVICE_CODE
    // The clusters' subtree records lie far apart (their roots are bottom nodes): fetched now,
    // together, rather than one miss at a time as the merges reach them.
    if (core::is_leaf_ref(ref))
      core::prefetch(v.tree.leaf_count + core::ref_index(ref));
    else
      core::prefetch(v.tree.node_sub + ref);
#endif
    items.set(j, Sweep::load(v.cluster_box[c]), ref, v.tree.scale);
  }
  items.close(n);
  // Nodes are numbered in the order they are made, inside the task's range of top node ids.
  std::uint32_t next_id = v.node_id(begin + 1);
  while (n > 1) {
    items.find_nearest(n, v.tree.scale);
    // Step: mutual pairs become nodes at the lower position (merge_mutual_pairs).
    auto make_node = [&](std::uint32_t i, std::uint32_t j, std::uint32_t at) {
      const std::uint32_t id = next_id++;
      const Box merged = Sweep::merge(items.box[i], items.box[j]);
      v.tree.children[2 * id] = items.ref[i];
      v.tree.children[2 * id + 1] = items.ref[j];
      v.tree.node_box[id] = Sweep::aabb(merged);
      v.tree.update_from_boxes<Sweep>(id, items.box[i], items.box[j], merged);  // children made before it
      rotate_top_node(v.tree, nullptr, id);  // keeps its box (top_rotate.hpp); one thread's nodes
      items.set(at, merged, id, v.tree.scale);
    };
    n = merge_mutual_pairs(items, n, make_node);
    items.close(n);
  }
  v.link(slot, items.ref[0]);
}

}  // namespace hlbvh::pipeline
