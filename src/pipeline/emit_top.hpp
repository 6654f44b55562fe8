// Stage 6, emit top: binned SAH (Wald 2007) over the cluster boxes, breadth-first through work
// queues. Per level: small tasks finish in one thread; large tasks are cut into chunks of
// clusters that bin with integer atomics into per-task bins (min/max of order-preserving float
// keys and integer counts, so the bins are the same whatever the timing; the largest tasks bin
// a sample, top_bin_stride), the best boundary is chosen, the clusters are partitioned stably by
// their centroids' side of it, and the children are pushed to the next queue. A node is
// numbered by its split position among the clusters, so numbering needs no atomics; its box
// comes from its children in the bounds stage.
// Backends whose threads build top tasks depth-first (the CPU) make the same tree by recursion
// instead (top_tree.hpp).
#pragma once

#include <utility>

#include "core/atomics.hpp"
#include "core/bits.hpp"
#include "core/emit.hpp"
#include "core/sah_bins.hpp"
#include "pipeline/bounds.hpp"
#include "pipeline/build_state.hpp"
#include "pipeline/top_block.hpp"
#include "pipeline/top_small.hpp"
#include "pipeline/top_tree.hpp"

namespace hlbvh::pipeline {

/// A box in a form that integer atomics can merge: order-preserving keys of its bounds.
struct AtomicBox {
  std::uint32_t lo[3], hi[3];
};

HLBVH_HD inline AtomicBox empty_atomic_box() { return {{~0u, ~0u, ~0u}, {0u, 0u, 0u}}; }

HLBVH_HD inline void atomic_merge(AtomicBox* dst, const core::Aabb& b) {
  const float lo[3] = {b.lo.x, b.lo.y, b.lo.z}, hi[3] = {b.hi.x, b.hi.y, b.hi.z};
  for (int a = 0; a < 3; ++a) {
    core::atomic_min(&dst->lo[a], core::float_to_key(lo[a]));
    core::atomic_max(&dst->hi[a], core::float_to_key(hi[a]));
  }
}

HLBVH_HD inline core::Aabb decode(const AtomicBox& a) {
  auto f = [](std::uint32_t k) { return core::key_to_float(k); };
  return {{f(a.lo[0]), f(a.lo[1]), f(a.lo[2])}, {f(a.hi[0]), f(a.hi[1]), f(a.hi[2])}};
}

/// A bin that integer atomics can merge.
struct AtomicBin {
  std::uint32_t count;
  AtomicBox box;
};

HLBVH_HD inline AtomicBin empty_atomic_bin() { return {0u, empty_atomic_box()}; }

HLBVH_HD inline void atomic_merge(AtomicBin* dst, const core::Bin& b) {
  if (b.count == 0) return;
  core::atomic_add(&dst->count, b.count);
  atomic_merge(&dst->box, b.box);
}

HLBVH_HD inline core::Bin decode(const AtomicBin& a) {
  if (a.count == 0) return core::empty_bin();
  return {decode(a.box), a.count};
}

/// Bins read (and decoded) where the atomics left them.
struct AtomicBinArray {
  const AtomicBin* bins;
  int nbins;
  HLBVH_HD core::Bin operator()(int axis, int i) const { return decode(bins[axis * nbins + i]); }
};

/// The split chosen for a large task.
struct TopDecision {
  int axis;  // -1: no useful boundary, split by count
  int bin;
};

/// Whether the cluster at position p of task t, whose centroid is `c`, goes to the left child:
/// by the bin of its centroid on the chosen axis (TopChoice::with_side's rule; `cut` is the task's
/// core::make_bin_cut of the decision).
HLBVH_HD inline bool goes_left(const TopTask& t, const TopDecision& d, const core::BinCut& cut, std::uint32_t p,
                               const core::Vec3& c) {
  if (d.axis < 0) return p - t.begin < (t.end - t.begin) / 2;
  return cut.left(c);
}

/// The cut of task t's decision (unused when it splits by count).
HLBVH_HD inline core::BinCut decision_cut(const TopTask& t, const TopDecision& d, int nb) {
  return core::make_bin_cut(core::make_bin_frame(t.cbounds, nb), d.axis < 0 ? 0 : d.axis, d.bin);
}

/// Index of the task that owns chunk j: the last task whose first chunk is <= j.
HLBVH_HD inline std::uint32_t owner_of_chunk(const std::uint32_t* chunk_begin, std::uint32_t tasks,
                                             std::uint32_t j) {
  std::uint32_t lo = 0, hi = tasks;  // upper_bound
  while (lo < hi) {
    const std::uint32_t mid = lo + (hi - lo) / 2;
    if (chunk_begin[mid] <= j)
      lo = mid + 1;
    else
      hi = mid;
  }
  return lo - 1;
}

template <class B, class Key>
void emit_top(B& be, BuildState<B, Key>& s) {
  const std::uint32_t C = s.num_clusters;
  s.top_level_offsets.assign(1, 0u);
  if (C == 1) {
    s.root = be.read(s.external.data());
    return;
  }
  constexpr std::uint32_t CH = B::kTopChunk;
  using Sweep = typename B::Sweep;
  const int nb = s.params.sah_bins;
  // Tasks of at most this many clusters are finished by one thread.
  std::uint32_t serial_max = kSmallTopTask;
  if constexpr (B::kTopBlockMax > 0) serial_max = be.top_block_size(C);

  auto perm = be.template alloc<std::uint32_t>(C);
  auto tmp = be.template alloc<std::uint32_t>(C);
  const TopView v{tree_view(s),       perm.data(),       s.cluster_box.data(), s.cluster_centroid.data(),
                  s.cluster_prims.data(), s.external.data(), nb};
  std::uint32_t* pm = perm.data();
  be.for_each(C, [=] HLBVH_LAMBDA(std::uint32_t i) { pm[i] = i; });

  // Step: the root task over all clusters, with their centroid bounds.
  const core::Vec3* ccen = s.cluster_centroid.data();
  const core::Aabb root_cb = be.reduce(
      C, core::empty_box(),
      [=] HLBVH_LAMBDA(std::uint32_t i) { return core::Aabb{ccen[i], ccen[i]}; },
      [] HLBVH_LAMBDA(const core::Aabb& a, const core::Aabb& b) { return core::merge(a, b); });
  const TopTask root_task{core::external_slot(C), 0u, C, 0u, root_cb};

  if constexpr (B::kTopBlockMax > 0) {
    // Backends whose threads build top tasks depth-first (the CPU): the same tree by recursion
    // (top_tree.hpp), subtree records included; no level lists (top_level_offsets stays empty).
    const std::uint32_t wide_min = std::max(serial_max + 1, C / be.threads());
    TopTreeBuilder<B>(be, v, tmp.data(), s.parallel.data(), serial_max, wide_min).build(root_task);
    s.root = be.read(s.external.data() + C);
    return;
  }

  // A device: level passes through work queues; a small task is finished on its level, by one
  // thread, so the host reads one counter per level.
  auto queue_a = be.template alloc<TopTask>(C);
  auto queue_b = be.template alloc<TopTask>(C);
  s.top_levels = be.template alloc<std::uint32_t>(C);
  be.write(queue_a.data(), root_task);
  TopTask* cur = queue_a.data();
  TopTask* next = queue_b.data();
  std::uint32_t* tp = tmp.data();
  std::uint32_t count = 1;
  while (count > 0) {
    const TopTask* in = cur;
    const std::uint32_t tasks = count;

    // Step: the small tasks, one thread each.
    be.for_each(tasks, [=] HLBVH_LAMBDA(std::uint32_t i) {
      const TopTask t = in[i];
      if (t.end - t.begin <= serial_max) build_small_top(v, t.slot, t.begin, t.end);
    }, 1);

    // Step: chunks of the large tasks, and each large task's rank among them.
    auto chunks = be.template alloc<std::uint32_t>(tasks);
    auto chunk_begin = be.template alloc<std::uint32_t>(tasks + 1);
    auto big = be.template alloc<std::uint32_t>(tasks);
    auto big_rank = be.template alloc<std::uint32_t>(tasks);
    std::uint32_t* nch = chunks.data();
    std::uint32_t* isbig = big.data();
    be.for_each(tasks, [=] HLBVH_LAMBDA(std::uint32_t i) {
      const std::uint32_t k = in[i].end - in[i].begin;
      isbig[i] = k > serial_max ? 1u : 0u;
      nch[i] = k > serial_max ? (k + CH - 1) / CH : 0u;
    });
    const std::uint32_t total_chunks = be.exclusive_scan(nch, chunk_begin.data(), tasks);
    if (total_chunks == 0) break;
    be.write(chunk_begin.data() + tasks, total_chunks);
    const std::uint32_t nbig = be.exclusive_scan(isbig, big_rank.data(), tasks);
    const std::uint32_t* cbeg = chunk_begin.data();
    const std::uint32_t* rank = big_rank.data();

    // Step: bin every chunk (the positions a large task's sample holds: top_bin_stride), then
    // merge its bins into its task's with atomics.
    auto bins = be.template alloc<AtomicBin>(static_cast<std::size_t>(nbig) * 3 * nb);
    AtomicBin* gb = bins.data();
    be.for_each(nbig * 3 * nb, [=] HLBVH_LAMBDA(std::uint32_t i) { gb[i] = empty_atomic_bin(); });
    be.for_each(total_chunks, [=] HLBVH_LAMBDA(std::uint32_t j) {
      const std::uint32_t ti = owner_of_chunk(cbeg, tasks, j);
      const TopTask t = in[ti];
      const core::BinFrame frame = core::make_bin_frame(t.cbounds, nb);
      const std::uint32_t p0 = t.begin + (j - cbeg[ti]) * CH;
      const std::uint32_t p1 = p0 + CH < t.end ? p0 + CH : t.end;
      AtomicBin* tb = gb + static_cast<std::size_t>(rank[ti]) * 3 * nb;
      const std::uint32_t stride = top_bin_stride(t.end - t.begin);
      const std::uint32_t first = first_binned(t.begin, p0, stride);
      if (CH == 1) {  // not `if constexpr`: nvcc's extended lambdas cannot first-capture there
        if (first != p0) return;  // not in the sample
        const std::uint32_t c = v.perm[p0];
        const core::Bin one{v.cluster_box[c], v.cluster_prims[c]};
        int bin[3];
        core::bin_indices(frame, v.cluster_centroid[c], bin);
        for (int a = 0; a < 3; ++a) atomic_merge(tb + a * nb + bin[a], one);
      } else {
        // Local bins in the backend's box form (SSE on the host), merged once per chunk.
        core::SweepBin<Sweep> local[3 * core::kMaxBins];
        for (int i = 0; i < 3 * nb; ++i) local[i] = core::SweepBin<Sweep>::empty();
        for (std::uint32_t p = first; p < p1; p += stride) {
          const std::uint32_t c = v.perm[p];
          core::bin_box(local, nb, frame, Sweep::load(v.cluster_box[c]), v.cluster_prims[c]);
        }
        for (int i = 0; i < 3 * nb; ++i) atomic_merge(tb + i, local[i].bin());
      }
    }, 1);

    // Step: the best boundary of each large task.
    auto decisions = be.template alloc<TopDecision>(nbig);
    TopDecision* dec = decisions.data();
    be.for_each(tasks, [=] HLBVH_LAMBDA(std::uint32_t i) {
      if (!isbig[i]) return;
      const AtomicBin* tb = gb + static_cast<std::size_t>(rank[i]) * 3 * nb;
      const core::BinSplit split = core::best_bin_split_at(AtomicBinArray{tb, nb}, nb, v.tree.scale);
      TopDecision d{-1, 0};
      if (split.valid) {
        d.axis = split.axis;
        d.bin = split.bin;
      }
      dec[rank[i]] = d;
    }, 4);

    // Step: stable partition. Left counts per chunk, scanned, give every cluster its place.
    auto left = be.template alloc<std::uint32_t>(total_chunks);
    auto left_begin = be.template alloc<std::uint32_t>(total_chunks + 1);
    std::uint32_t* lc = left.data();
    be.for_each(total_chunks, [=] HLBVH_LAMBDA(std::uint32_t j) {
      const std::uint32_t ti = owner_of_chunk(cbeg, tasks, j);
      const TopTask t = in[ti];
      const TopDecision d = dec[rank[ti]];
      const core::BinCut cut = decision_cut(t, d, nb);
      const std::uint32_t p0 = t.begin + (j - cbeg[ti]) * CH;
      const std::uint32_t p1 = p0 + CH < t.end ? p0 + CH : t.end;
      std::uint32_t c = 0;
      for (std::uint32_t p = p0; p < p1; ++p) c += goes_left(t, d, cut, p, v.cluster_centroid[v.perm[p]]) ? 1u : 0u;
      lc[j] = c;
    }, 1);
    const std::uint32_t total_left = be.exclusive_scan(lc, left_begin.data(), total_chunks);
    be.write(left_begin.data() + total_chunks, total_left);
    const std::uint32_t* lb = left_begin.data();
    // The children's centroid bounds, gathered here as the clusters are placed (exact, and
    // order-independent: min/max of keys).
    auto child_cb = be.template alloc<AtomicBox>(2 * static_cast<std::size_t>(nbig));
    AtomicBox* ccb = child_cb.data();
    be.for_each(2 * nbig, [=] HLBVH_LAMBDA(std::uint32_t i) { ccb[i] = empty_atomic_box(); });
    be.for_each(total_chunks, [=] HLBVH_LAMBDA(std::uint32_t j) {
      const std::uint32_t ti = owner_of_chunk(cbeg, tasks, j);
      const TopTask t = in[ti];
      const TopDecision d = dec[rank[ti]];
      const core::BinCut cut = decision_cut(t, d, nb);
      const std::uint32_t first = cbeg[ti];
      const std::uint32_t nleft = lb[first + nch[ti]] - lb[first];
      const std::uint32_t p0 = t.begin + (j - first) * CH;
      const std::uint32_t p1 = p0 + CH < t.end ? p0 + CH : t.end;
      std::uint32_t l = lb[j] - lb[first];  // lefts before this chunk within the task
      core::SideBounds<Sweep> side_cb;  // each side's centroid bounds (SSE on the host)
      for (std::uint32_t p = p0; p < p1; ++p) {
        const std::uint32_t c = v.perm[p];
        const core::Vec3 centroid = v.cluster_centroid[c];
        const bool to_left = goes_left(t, d, cut, p, centroid);
        const std::uint32_t dst = to_left ? t.begin + l++ : t.begin + nleft + (p - t.begin - l);
        tp[dst] = c;
        side_cb.add(to_left, centroid);
      }
      for (int side = 0; side < 2; ++side) {
        const core::Aabb cb = side_cb.aabb(side);
        if (!core::is_empty(cb)) atomic_merge(ccb + 2 * rank[ti] + side, cb);
      }
    }, 1);
    be.for_each(total_chunks, [=] HLBVH_LAMBDA(std::uint32_t j) {
      const std::uint32_t ti = owner_of_chunk(cbeg, tasks, j);
      const std::uint32_t p0 = in[ti].begin + (j - cbeg[ti]) * CH;
      const std::uint32_t p1 = p0 + CH < in[ti].end ? p0 + CH : in[ti].end;
      for (std::uint32_t p = p0; p < p1; ++p) v.perm[p] = tp[p];
    }, 4);

    // Step: the nodes of the large tasks, and their children into the next queue.
    const std::uint32_t level_base = s.top_level_offsets.back();
    std::uint32_t* level = s.top_levels.data() + level_base;
    std::uint8_t* parallel = s.parallel.data();
    count = be.template push_queue<TopTask, 2>(
        tasks,
        [=] HLBVH_LAMBDA(std::uint32_t i) {
          core::Emit<TopTask, 2> out;
          level[i] = core::kInvalid;
          if (!isbig[i]) return out;
          const TopTask t = in[i];
          const std::uint32_t first = cbeg[i];
          const std::uint32_t m = t.begin + (lb[first + nch[i]] - lb[first]);
          const std::uint32_t id = v.node_id(m);
          v.link(t.slot, id);
          level[i] = id;
          parallel[id] = kLevelNode;
          const std::uint32_t lo[2] = {t.begin, m}, hi[2] = {m, t.end};
          for (std::uint32_t side = 0; side < 2; ++side) {
            if (hi[side] - lo[side] == 1)
              v.link(core::child_slot(id, side), v.external[v.perm[lo[side]]]);
            else
              out.push(TopTask{core::child_slot(id, side), lo[side], hi[side], 0u, decode(ccb[2 * rank[i] + side])});
          }
          return out;
        },
        next);
    s.top_level_offsets.push_back(level_base + tasks);
    std::swap(cur, next);
  }

  s.root = be.read(s.external.data() + C);
}

}  // namespace hlbvh::pipeline
