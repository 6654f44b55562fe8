// The top level on backends whose threads build top tasks depth-first (kTopBlockMax > 0: the
// CPU): the tree of the level passes (same bins, boundaries, stable partitions and node numbers,
// as TopBlockBuilder's node step gives them), made from the root down. A task of more than
// serial_max clusters makes one node; its smaller child goes to a parallel task and this
// thread goes on with the larger, so that the recursion is at most log2(C) deep whatever the
// splits. A task that holds at least a thread's share of all the clusters bins and partitions
// with every thread. Tasks of at most serial_max clusters are TopBlockBuilder's, in one thread.
//
// One level pass costs about ten parallel regions whatever its work: on a scene of 7.7K
// clusters the first levels took 0.4 ms at 2 threads, more than at one (docs/PERFORMANCE.md,
// change 79). Here only the nodes that use every thread cost regions, four each. Each node's
// subtree record is made once its children's are (the bounds stage has nothing left to do),
// and finalize walks these nodes the same way (walk_top_tree in finalize.hpp).
// Host only.
#pragma once

#include <algorithm>
#include <cstdint>
#include <vector>

#include "core/sah_bins.hpp"
#include "core/sweep_box.hpp"
#include "pipeline/top_block.hpp"
#include "pipeline/top_rotate.hpp"
#include "pipeline/tree_view.hpp"

namespace hlbvh::pipeline {

template <class B>
class TopTreeBuilder {
 public:
  /// Tasks of at most `serial_max` clusters go to one thread; those of at least `wide_min` are
  /// split by all threads. `parallel` flags the nodes made here kLevelNode: finalize walks
  /// them apart from the one-thread subtrees below.
  TopTreeBuilder(B& be, const TopView& v, std::uint32_t* tmp, std::uint8_t* parallel, std::uint32_t serial_max,
                 std::uint32_t wide_min)
      : be_(be), v_(v), tmp_(tmp), parallel_(parallel), serial_max_(serial_max), wide_min_(wide_min) {}

  void build(TopTask t) {
    // Should a split throw, the group's destructor cancels and waits for the tasks it runs.
    typename B::TaskGroup smaller;
    std::vector<std::uint32_t> path;  // the nodes made here, each the parent of the next
    while (t.end - t.begin > serial_max_) {
      const TopSplit sp = t.end - t.begin >= wide_min_
                              ? split_wide(t)
                              : TopBlockBuilder(v_, tmp_).split(t.begin, t.end, t.cbounds);
      const std::uint32_t id = v_.node_id(sp.mid);
      v_.link(t.slot, id);
      parallel_[id] = kLevelNode;
      path.push_back(id);
      const TopTask left{core::child_slot(id, 0), t.begin, sp.mid, 0u, sp.cb[0]};
      const TopTask right{core::child_slot(id, 1), sp.mid, t.end, 0u, sp.cb[1]};
      const bool left_smaller = sp.mid - t.begin <= t.end - sp.mid;
      smaller.run([this, task = left_smaller ? left : right] { build(task); });
      t = left_smaller ? right : left;
    }
    TopBlockBuilder(v_, tmp_).build(t.slot, t.begin, t.end, t.cbounds);
    smaller.wait();
    for (std::size_t i = path.size(); i-- > 0;) finish_top_node(v_.tree, parallel_, path[i]);
  }

 private:
  using Sweep = core::DefaultSweep;
  static constexpr std::uint32_t kChunk = B::kTopWideChunk;

  /// TopBlockBuilder::split with every thread: bins per chunk, merged exactly (min/max and
  /// counts), the same choice, then a stable partition through tmp by per-chunk left counts. A
  /// sampled task's bins (a thousand or two positions) are one thread's work.
  TopSplit split_wide(const TopTask& t) {
    const std::uint32_t k = t.end - t.begin;
    const std::uint32_t chunks = (k + kChunk - 1) / kChunk;
    const int nb = v_.bins;
    const core::BinFrame frame = core::make_bin_frame(t.cbounds, nb);
    const std::uint32_t begin = t.begin, end = t.end;
    auto chunk_end = [=](std::uint32_t c) { return begin + (c + 1) * kChunk < end ? begin + (c + 1) * kChunk : end; };

    // Step: the bins (bin_positions): of the sample, or of each chunk (as one thread's task
    // bins) and then their sum.
    core::Bin bins[3 * core::kMaxBins];
    const std::uint32_t stride = top_bin_stride(k);
    if (stride > 1) {
      bin_positions(v_, begin, end, stride, frame, bins);
    } else {
      std::vector<core::Bin> chunk_bins(static_cast<std::size_t>(chunks) * 3 * nb);
      be_.for_each(chunks, [&](std::uint32_t c) {
        bin_positions(v_, begin + c * kChunk, chunk_end(c), 1, frame,
                      chunk_bins.data() + static_cast<std::size_t>(c) * 3 * nb);
      }, 1);
      for (int i = 0; i < 3 * nb; ++i) {
        bins[i] = core::empty_bin();
        for (std::uint32_t c = 0; c < chunks; ++c) {
          const core::Bin& b = chunk_bins[static_cast<std::size_t>(c) * 3 * nb + i];
          bins[i] = {core::merge(bins[i].box, b.box), bins[i].count + b.count};
        }
      }
    }
    const TopChoice choice = choose_top_split(bins, frame, v_.tree.scale, begin, k);

    // Step: stable partition: each chunk's lefts counted, scanned, then every cluster written
    // to its place in tmp, each side's centroid bounds on the way; then back into perm.
    std::vector<std::uint32_t> lefts(chunks + 1, 0u);
    std::vector<core::SideBounds<Sweep>> sides(chunks);
    std::uint32_t nleft = 0;
    choice.with_side([&](auto side_of) {
      be_.for_each(chunks, [&](std::uint32_t c) {
        std::uint32_t n = 0;
        for (std::uint32_t p = begin + c * kChunk, e = chunk_end(c); p < e; ++p)
          n += side_of(p, v_.cluster_centroid[v_.perm[p]]) ? 1u : 0u;
        lefts[c + 1] = n;
      }, 1);
      for (std::uint32_t c = 0; c < chunks; ++c) lefts[c + 1] += lefts[c];
      nleft = lefts[chunks];
      be_.for_each(chunks, [&](std::uint32_t c) {
        std::uint32_t l = begin + lefts[c];
        std::uint32_t r = begin + nleft + (c * kChunk - lefts[c]);
        core::SideBounds<Sweep> side;
        for (std::uint32_t p = begin + c * kChunk, e = chunk_end(c); p < e; ++p) {
          const std::uint32_t cl = v_.perm[p];
          const core::Vec3& centroid = v_.cluster_centroid[cl];
          const bool left = side_of(p, centroid);
          tmp_[left ? l++ : r++] = cl;
          side.add(left, centroid);
        }
        sides[c] = side;
      }, 1);
    });
    be_.for_each(chunks, [&](std::uint32_t c) {
      const std::uint32_t b = begin + c * kChunk;
      std::copy(tmp_ + b, tmp_ + chunk_end(c), v_.perm + b);  // vectorized, where the loop was not
    }, 1);
    core::SideBounds<Sweep> side;
    for (std::uint32_t c = 0; c < chunks; ++c) {
      side.left = Sweep::merge(side.left, sides[c].left);
      side.right = Sweep::merge(side.right, sides[c].right);
    }
    return {begin + nleft, {side.aabb(0), side.aabb(1)}};
  }

  B& be_;
  const TopView& v_;
  std::uint32_t* tmp_;
  std::uint8_t* parallel_;
  std::uint32_t serial_max_;
  std::uint32_t wide_min_;
};

}  // namespace hlbvh::pipeline
