// A top-level task small enough for one thread: its whole subtree built serially, in the spirit
// of the seed's small tasks finished inside one block.
#pragma once

#include <cstdint>

#include "core/bits.hpp"
#include "core/refs.hpp"
#include "core/sweep_box.hpp"
#include "pipeline/tree_view.hpp"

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

/// The whole subtree of a small task in one thread, with a full-sweep SAH (every split position
/// along each axis of the centroid-sorted clusters): better than bins at this size, and cheap,
/// since each axis is sorted once and partitions keep the order. `Sweep` does the box arithmetic
/// (core/sweep_box.hpp: SSE on the host, plain floats on a device; the same tree either way).
template <class Sweep = core::DefaultSweep>
HLBVH_HD inline void build_small_top(const TopView& v, std::uint32_t slot, std::uint32_t begin,
                                     std::uint32_t end) {
  using Box = typename Sweep::Box;
  constexpr std::uint32_t K = kSmallTopTask;
  const std::uint32_t k = end - begin;
  std::uint32_t cid[K], weight[K];
  Box box[K];
  core::Vec3 cen[K];
  std::uint8_t ord[3][K], tmp[K], left[K];
  for (std::uint32_t j = 0; j < k; ++j) {
    cid[j] = v.perm[begin + j];
    box[j] = Sweep::load(v.cluster_box[cid[j]]);
    cen[j] = v.cluster_centroid[cid[j]];
    weight[j] = v.cluster_prims[cid[j]];
  }
  // Step: sort the clusters along each axis; ties keep the permutation order. An item is the
  // centroid coordinate as an order-preserving integer (-0 made +0, so that it ties with +0 as
  // in a float comparison) above the position j: unique integers, compared without indirection.
  // Insertion sort: the permutation is close to Morton order, so few items move far.
  for (int a = 0; a < 3; ++a) {
    std::uint64_t item[K];
    for (std::uint32_t j = 0; j < k; ++j)
      item[j] = std::uint64_t{core::float_to_key(core::canonical_zero(core::get(cen[j], a)))} << 32 | j;
    core::insertion_sort(item, k);
    for (std::uint32_t j = 0; j < k; ++j) ord[a][j] = static_cast<std::uint8_t>(item[j]);
  }

  struct Frame {
    std::uint32_t slot, begin, end;  // range of positions in the sorted orders
  };
  Frame stack[K];
  std::uint32_t created[K];
  float right_cost[K];  // weight times half area of the clusters at and after a position
  int sp = 0, nc = 0;
  stack[sp++] = {slot, 0u, k};
  while (sp > 0) {
    const Frame f = stack[--sp];
    if (f.end - f.begin == 1) {
      v.link(f.slot, v.external[cid[ord[0][f.begin]]]);
      continue;
    }
    if (f.end - f.begin == 2) {
      // Every axis makes the same two children at the same cost (a sum of the same two
      // products), so the sweep would keep the first: axis 0, whose order ord[0] is.
      const std::uint8_t a = ord[0][f.begin], b = ord[0][f.begin + 1];
      const std::uint32_t id = v.node_id(begin + f.begin + 1);
      v.link(f.slot, id);
      v.tree.node_box[id] = Sweep::aabb(Sweep::merge(box[a], box[b]));
      created[nc++] = id;
      v.link(core::child_slot(id, 0), v.external[cid[a]]);
      v.link(core::child_slot(id, 1), v.external[cid[b]]);
      continue;
    }
    // Step: the cheapest split position over the three axes (ties: lower axis, lower position).
    int best_axis = 0;
    std::uint32_t best_pos = 0;
    float best_cost = 0.0f;
    Box node = Sweep::empty();
    auto consider = [&](float cost, int a, std::uint32_t pos) {
      if (best_pos == 0 || cost < best_cost) {
        best_cost = cost;
        best_axis = a;
        best_pos = pos;
      }
    };
    if (f.end - f.begin == 3) {
      // Three clusters: the sweep's six costs from three single and three pair areas (a union
      // is exact in any order), in the sweep's order and with its arithmetic.
      const std::uint32_t b0 = f.begin;
      float single[3], pair[3];  // by slot in ord[0]; pair[s]: the two clusters other than slot s
      for (std::uint32_t s = 0; s < 3; ++s) {
        left[ord[0][b0 + s]] = static_cast<std::uint8_t>(s);
        single[s] = Sweep::area(box[ord[0][b0 + s]], v.tree.scale);
        pair[s] = Sweep::area(Sweep::merge(box[ord[0][b0 + (s + 1) % 3]], box[ord[0][b0 + (s + 2) % 3]]), v.tree.scale);
      }
      for (int a = 0; a < 3; ++a) {
        const std::uint8_t o0 = ord[a][b0], o1 = ord[a][b0 + 1], o2 = ord[a][b0 + 2];
        consider(static_cast<float>(weight[o0]) * single[left[o0]] +
                     static_cast<float>(weight[o2] + weight[o1]) * pair[left[o0]],
                 a, b0 + 1);
        consider(static_cast<float>(weight[o0] + weight[o1]) * pair[left[o2]] +
                     static_cast<float>(weight[o2]) * single[left[o2]],
                 a, b0 + 2);
      }
      node = Sweep::merge(Sweep::merge(box[ord[0][b0]], box[ord[0][b0 + 1]]), box[ord[0][b0 + 2]]);
    } else {
      for (int a = 0; a < 3; ++a) {
        Box acc = Sweep::empty();
        std::uint32_t w = 0;
        for (std::uint32_t i = f.end - 1; i > f.begin; --i) {
          acc = Sweep::merge(acc, box[ord[a][i]]);
          w += weight[ord[a][i]];
          right_cost[i] = static_cast<float>(w) * Sweep::area(acc, v.tree.scale);
        }
        acc = Sweep::empty();
        w = 0;
        for (std::uint32_t i = f.begin; i + 1 < f.end; ++i) {
          acc = Sweep::merge(acc, box[ord[a][i]]);
          w += weight[ord[a][i]];
          consider(static_cast<float>(w) * Sweep::area(acc, v.tree.scale) + right_cost[i + 1], a, i + 1);
        }
        if (a == 0) node = Sweep::merge(acc, box[ord[0][f.end - 1]]);
      }
    }
    // Step: the other two orders follow the chosen side of each cluster, stably.
    for (std::uint32_t i = f.begin; i < f.end; ++i) left[ord[best_axis][i]] = i < best_pos ? 1 : 0;
    for (int a = 0; a < 3; ++a) {
      if (a == best_axis) continue;
      std::uint32_t nl = 0, nr = best_pos - f.begin;
      for (std::uint32_t i = f.begin; i < f.end; ++i) {
        const std::uint8_t j = ord[a][i];
        tmp[left[j] ? nl++ : nr++] = j;
      }
      for (std::uint32_t i = f.begin; i < f.end; ++i) ord[a][i] = tmp[i - f.begin];
    }
    const std::uint32_t id = v.node_id(begin + best_pos);
    v.link(f.slot, id);
    v.tree.node_box[id] = Sweep::aabb(node);
    created[nc++] = id;
    stack[sp++] = {core::child_slot(id, 1), best_pos, f.end};
    stack[sp++] = {core::child_slot(id, 0), f.begin, best_pos};
  }
  // Step: the final order of the clusters, and subtrees bottom-up (children come after parents).
  for (std::uint32_t j = 0; j < k; ++j) v.perm[begin + j] = cid[ord[0][j]];
  for (int j = nc - 1; j >= 0; --j) v.tree.update(created[j], false);
}

}  // namespace hlbvh::pipeline
