// A top-level task built depth-first by one CPU thread: the binned SAH of the level passes
// (same bins, same boundary, same stable partition, same children's centroid bounds), recursed
// in one thread instead of one level pass per depth. The bins are exact (min/max and integer
// counts), so the tree is the one the level passes build, byte for byte. Used by backends whose
// top_block_size() says which tasks are small enough (the CPU); small tasks still get the
// clustering of top_small.hpp.
#pragma once

#include <algorithm>
#include <cstdint>

#include "core/cpu_features.hpp"
#include "core/sah_bins.hpp"
#include "core/sweep_box.hpp"
#include "pipeline/top_rotate.hpp"
#include "pipeline/top_small.hpp"

namespace hlbvh::pipeline {

/// Tasks of at least kTopBinSampleFrom clusters bin a sample of about kTopBinSample: every
/// stride-th position from the task's first. Binning all of them made the binned levels
/// O(C log C); on the largest tasks the sample's boundary costs about what the full bins' does.
/// Below that size a sample can miss the few large clusters that decide the split (from 2048
/// clusters up, cocoa's SAH / sweep read 1.039 instead of 1.004); from 8192 up it measured
/// within 0.2% on every mesh (docs/PERFORMANCE.md, change 90). The partition still places
/// every cluster by its own centroid.
inline constexpr std::uint32_t kTopBinSample = 1024;
inline constexpr std::uint32_t kTopBinSampleFrom = 8 * kTopBinSample;

/// The binning stride of a task of k clusters (1: every position).
HLBVH_HD inline std::uint32_t top_bin_stride(std::uint32_t k) {
  return k >= kTopBinSampleFrom ? k / kTopBinSample : 1u;
}

/// The first position at or after p that a task starting at `begin` bins with `stride`.
HLBVH_HD inline std::uint32_t first_binned(std::uint32_t begin, std::uint32_t p, std::uint32_t stride) {
  return begin + (p - begin + stride - 1) / stride * stride;
}

/// One node of a top task: where the stable partition cut its positions and each side's
/// centroid bounds (exact). The node's box comes from its children once they are built
/// (TreeView::update): a sampled task's bins do not cover every cluster.
struct TopSplit {
  std::uint32_t mid;
  core::Aabb cb[2];
};

/// A node's boundary as the binning chose it, and which of the task's positions go left.
struct TopChoice {
  bool valid;  // false: no boundary separates anything; split by count
  core::BinCut cut;
  std::uint32_t begin, k;  // the task's first position and size

  /// Calls f with the test of which positions go left, as a function of (q, centroid): by the
  /// centroid's bin on the chosen axis (the bin it was, or would have been, binned into), or by
  /// count where no boundary separates anything (as the level pass). One form per axis, so that
  /// the coordinate the cut reads is a fixed load (core::get by a variable axis cost the
  /// partitions a copy of the centroid and two tests per cluster).
  template <class F>
  void with_side(F&& f) const {
    const core::BinCut c = cut;
    const std::uint32_t b = begin, half = k / 2;
    if (!valid)
      f([b, half](std::uint32_t q, const core::Vec3&) { return q - b < half; });
    else if (c.axis == 0)
      f([c](std::uint32_t, const core::Vec3& p) { return c.left_on(p.x); });
    else if (c.axis == 1)
      f([c](std::uint32_t, const core::Vec3& p) { return c.left_on(p.y); });
    else
      f([c](std::uint32_t, const core::Vec3& p) { return c.left_on(p.z); });
  }
};

/// The choice from a task's 3 * nb merged bins.
inline TopChoice choose_top_split(const core::Bin* bins, const core::BinFrame& frame, core::AreaScale scale,
                                  std::uint32_t begin, std::uint32_t k) {
  const core::BinSplit split = core::best_bin_split(bins, frame.bins, scale);
  return {split.valid, core::make_bin_cut(frame, split.axis, split.bin), begin, k};
}

/// Bins positions begin, begin + stride, ... (below end) of the permutation along the three
/// axes into bins[0, 3 * nb), their boxes in the sweep's box form (SSE on the host: one min and
/// one max per bin update; the same values as core::bin_add). Neighbours in the permutation are
/// neighbours in space and tend to fall into the same bins, so two bin sets take turns
/// (breaking the chain of updates through memory) and are merged after; min/max and counts
/// make the merge exact. Where the CPU has AVX, simd_clustering::bin_wide makes the same bins
/// with a bin's box in one register.
inline void bin_positions(const TopView& v, std::uint32_t begin, std::uint32_t end, std::uint32_t stride,
                          const core::BinFrame& frame, core::Bin* bins) {
#if HLBVH_AVX_CLUSTERING
  if (core::cpu_has_avx()) {
    simd_clustering::bin_wide(v.perm, v.cluster_box, v.cluster_prims, begin, end, stride, frame, bins);
    return;
  }
#endif
  using Sweep = core::DefaultSweep;
  using SweepBin = core::SweepBin<Sweep>;
  const int nb = frame.bins;
  SweepBin even[3 * core::kMaxBins], odd[3 * core::kMaxBins];
  for (int i = 0; i < 3 * nb; ++i) even[i] = odd[i] = SweepBin::empty();
  auto bin_one = [&](SweepBin* set, std::uint32_t p) {
    const std::uint32_t c = v.perm[p];
    core::bin_box(set, nb, frame, Sweep::load(v.cluster_box[c]), v.cluster_prims[c]);
  };
  std::uint32_t p = begin;
  for (; p + stride < end; p += 2 * stride) {
    bin_one(even, p);
    bin_one(odd, p + stride);
  }
  if (p < end) bin_one(even, p);
  for (int i = 0; i < 3 * nb; ++i)
    bins[i] = {Sweep::aabb(Sweep::merge(even[i].box, odd[i].box)), even[i].count + odd[i].count};
}

class TopBlockBuilder {
 public:
  /// Nodes on a path of larger children that one call builds by its loop (below).
  static constexpr int kChain = 64;

  /// `tmp` has a slot for every position of the permutation (tasks own disjoint ranges).
  /// `chain`: at most kChain; less only to test the recursion past a chain.
  explicit TopBlockBuilder(const TopView& v, std::uint32_t* tmp, int chain = kChain)
      : v_(v), tmp_(tmp), chain_(chain < 1 ? 1 : chain > kChain ? kChain : chain) {}

  /// Builds the task over permutation positions [begin, end) whose clusters' centroids lie in
  /// `cbounds` (exact), linking its root into `slot`. Each node's smaller child is built by
  /// recursion and the larger one by the loop, so the recursion stays shallow whatever the
  /// splits (log2(k) deep, plus one level per kChain nodes of a path of larger children); the
  /// loop's nodes get their subtree records from the deepest up once their subtrees are done.
  void build(std::uint32_t slot, std::uint32_t begin, std::uint32_t end, core::Aabb cbounds) {
    std::uint32_t chain[kChain];
    int depth = 0;
    while (end - begin > kSmallTopTask && depth < chain_) {
      const TopSplit sp = split(begin, end, cbounds);
      const std::uint32_t id = v_.node_id(sp.mid);
      v_.link(slot, id);
      chain[depth++] = id;
      if (sp.mid - begin <= end - sp.mid) {
        build(core::child_slot(id, 0), begin, sp.mid, sp.cb[0]);
        slot = core::child_slot(id, 1);
        begin = sp.mid;
        cbounds = sp.cb[1];
      } else {
        build(core::child_slot(id, 1), sp.mid, end, sp.cb[1]);
        slot = core::child_slot(id, 0);
        end = sp.mid;
        cbounds = sp.cb[0];
      }
    }
    if (end - begin > kSmallTopTask)
      build(slot, begin, end, cbounds);  // the rest of a path longer than the chain
    else if (end - begin == 1)
      v_.link(slot, v_.external[v_.perm[begin]]);
    else
      build_small_top(v_, slot, begin, end);
    // Deepest first (top_rotate.hpp): one thread's nodes, whose flags are all the same.
    while (depth > 0) finish_top_node(v_.tree, nullptr, chain[--depth]);
  }

  /// The binned SAH node over positions [begin, end) (at least two), its positions partitioned.
  TopSplit split(std::uint32_t begin, std::uint32_t end, const core::Aabb& cbounds) {
    const std::uint32_t k = end - begin;
    const core::BinFrame frame = core::make_bin_frame(cbounds, v_.bins);
    // Step: the bins along the three axes, of a sample when the task is large (bin_positions).
    core::Bin bins[3 * core::kMaxBins];
    bin_positions(v_, begin, end, top_bin_stride(k), frame, bins);
    const TopChoice choice = choose_top_split(bins, frame, v_.tree.scale, begin, k);

    // Step: stable partition in one pass: lefts move down in place (never past their reader),
    // rights wait in tmp; each side's centroid bounds on the way.
    core::SideBounds<Sweep> side_cb;
    std::uint32_t l = 0;
    choice.with_side([&](auto side_of) {
      std::uint32_t r = 0;
      for (std::uint32_t q = begin; q < end; ++q) {
        const std::uint32_t c = v_.perm[q];
        const core::Vec3& centroid = v_.cluster_centroid[c];
        const bool left = side_of(q, centroid);
        if (left)
          v_.perm[begin + l++] = c;
        else
          tmp_[begin + r++] = c;
        side_cb.add(left, centroid);
      }
      // A copy the library vectorizes (GCC left this loop scalar: 8 instructions a cluster).
      std::copy(tmp_ + begin, tmp_ + begin + r, v_.perm + begin + l);
    });
    return {begin + l, {side_cb.aabb(0), side_cb.aabb(1)}};
  }

 private:
  using Sweep = core::DefaultSweep;
  const TopView& v_;
  std::uint32_t* tmp_;
  int chain_;
};

}  // namespace hlbvh::pipeline
