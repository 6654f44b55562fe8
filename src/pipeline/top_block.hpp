// A top-level task built depth-first by one CPU thread: the binned SAH of the level passes
// (same bins, same boundary, same stable partition, same children's centroid bounds), recursed
// in one thread instead of one level pass per depth. The bins are exact (min/max and integer
// counts), so the tree is the one the level passes build, byte for byte. Used by backends whose
// top_block_size() says which tasks are small enough (the CPU); small tasks still get the
// clustering of top_small.hpp.
#pragma once

#include <cstdint>

#include "core/sah_bins.hpp"
#include "core/sweep_box.hpp"
#include "pipeline/top_small.hpp"

namespace hlbvh::pipeline {

class TopBlockBuilder {
 public:
  /// `tmp` and `bin_codes` have a slot for every position of the permutation (tasks own
  /// disjoint ranges).
  TopBlockBuilder(const TopView& v, std::uint32_t* tmp, std::uint32_t* bin_codes)
      : v_(v), tmp_(tmp), bin_codes_(bin_codes) {}

  /// Builds the task over permutation positions [begin, end) whose clusters' centroids lie in
  /// `cbounds` (exact), linking its root into `slot`.
  void build(std::uint32_t slot, std::uint32_t begin, std::uint32_t end, const core::Aabb& cbounds) {
    const std::uint32_t k = end - begin;
    if (k == 1) {
      v_.link(slot, v_.external[v_.perm[begin]]);
      return;
    }
    if (k <= kSmallTopTask) {
      build_small_top(v_, slot, begin, end);
      return;
    }
    const int nb = v_.bins;
    const core::BinFrame frame = core::make_bin_frame(cbounds, nb);

    // Step: bins along the three axes, their boxes in the sweep's box form (SSE on the host:
    // one min and one max per bin update; the same values as core::bin_add). Neighbours in the
    // permutation are neighbours in space and tend to fall into the same bins, so two bin sets
    // take turns (breaking the chain of updates through memory) and are merged after; min/max
    // and counts make the merge exact. Each position keeps its three bins, a byte each, for the
    // partition.
    using Sweep = core::DefaultSweep;
    using SweepBin = core::SweepBin<Sweep>;
    SweepBin even[3 * core::kMaxBins], odd[3 * core::kMaxBins];
    for (int i = 0; i < 3 * nb; ++i) even[i] = odd[i] = SweepBin::empty();
    auto bin_one = [&](SweepBin* set, std::uint32_t p) {
      const std::uint32_t c = v_.perm[p];
      bin_codes_[p] = core::bin_box(set, nb, frame, Sweep::load(v_.cluster_box[c]), v_.cluster_prims[c]);
    };
    std::uint32_t p = begin;
    for (; p + 1 < end; p += 2) {
      bin_one(even, p);
      bin_one(odd, p + 1);
    }
    if (p < end) bin_one(even, p);
    core::Bin bins[3 * core::kMaxBins];
    for (int i = 0; i < 3 * nb; ++i)
      bins[i] = {Sweep::aabb(Sweep::merge(even[i].box, odd[i].box)), even[i].count + odd[i].count};
    const core::BinSplit split = core::best_bin_split(bins, nb, v_.tree.scale);
    core::Aabb node = core::empty_box();
    for (int i = 0; i < nb; ++i) node = core::merge(node, bins[i].box);

    // Step: stable partition in one pass: lefts move down in place (never past their reader),
    // rights wait in tmp; each side's centroid bounds on the way.
    const bool by_count = !split.valid;  // no useful boundary: by count, as the level pass
    const int last_left = split.bin;
    core::SideBounds<Sweep> side_cb;
    std::uint32_t l = 0, r = 0;
    for (std::uint32_t p = begin; p < end; ++p) {
      const std::uint32_t c = v_.perm[p];
      const bool left = by_count ? p - begin < k / 2 : core::bin_of(bin_codes_[p], split.axis) <= last_left;
      if (left)
        v_.perm[begin + l++] = c;
      else
        tmp_[begin + r++] = c;
      side_cb.add(left, v_.cluster_centroid[c]);
    }
    const core::Aabb cb[2] = {side_cb.aabb(0), side_cb.aabb(1)};
    const std::uint32_t nleft = l;
    for (std::uint32_t j = 0; j < r; ++j) v_.perm[begin + nleft + j] = tmp_[begin + j];

    // Step: the node, its children, then its subtree from theirs.
    const std::uint32_t m = begin + nleft;
    const std::uint32_t id = v_.node_id(m);
    v_.link(slot, id);
    v_.tree.node_box[id] = node;
    build(core::child_slot(id, 0), begin, m, cb[0]);
    build(core::child_slot(id, 1), m, end, cb[1]);
    v_.tree.update(id, false);
  }

 private:
  const TopView& v_;
  std::uint32_t* tmp_;
  std::uint32_t* bin_codes_;
};

/// A task one thread finishes: depth-first binned SAH where the backend has top blocks
/// (kTopBlockMax > 0), else the clustering of a small task. A function rather than
/// `if constexpr` in the stage's lambda, which nvcc's extended lambdas do not allow.
template <std::uint32_t kTopBlockMax>
HLBVH_HD inline void build_serial_top(const TopView& v, std::uint32_t* tmp, std::uint32_t* bin_codes,
                                      const TopTask& t) {
  if constexpr (kTopBlockMax == 0) {
    build_small_top(v, t.slot, t.begin, t.end);
  } else {
    TopBlockBuilder(v, tmp, bin_codes).build(t.slot, t.begin, t.end, t.cbounds);
  }
}

}  // namespace hlbvh::pipeline
