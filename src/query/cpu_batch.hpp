// A batch of queries on the CPU: oneTBB over chunks of queries, a fixed stack per chunk, and the
// rerun of queries whose path is deeper than that stack with one sized for the tree's depth.
#pragma once

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <atomic>
#include <cstddef>
#include <cstdint>
#include <mutex>
#include <vector>

#include "hlbvh/bvh.hpp"
#include "hlbvh/query.hpp"
#include "query/traverse_ray.hpp"

namespace hlbvh::query {

/// Runs f() with `threads` workers (0: all cores).
template <class F>
void with_threads(int threads, F&& f) {
  if (threads <= 0) {
    f();
    return;
  }
  tbb::task_arena arena(threads);
  arena.execute(f);
}

/// Sums of the counters of a batch.
struct BatchTotals {
  std::atomic<std::uint64_t> nodes{0}, prims{0};
  std::atomic<std::uint32_t> max_nodes{0};

  void add(std::uint64_t n, std::uint64_t p, std::uint32_t m) {
    nodes.fetch_add(n, std::memory_order_relaxed);
    prims.fetch_add(p, std::memory_order_relaxed);
    std::uint32_t cur = max_nodes.load(std::memory_order_relaxed);
    while (m > cur && !max_nodes.compare_exchange_weak(cur, m, std::memory_order_relaxed)) {
    }
  }
};

/// Fills the caller's stats (keeping its nodes_per_query pointer).
inline void store_stats(QueryStats* stats, std::size_t count, const BatchTotals& t) {
  if (!stats) return;
  stats->queries = count;
  stats->nodes_visited = t.nodes.load();
  stats->prims_tested = t.prims.load();
  stats->max_nodes_visited = t.max_nodes.load();
}

/// The capacity that serves every path of the tree: one entry per level below the root.
class DeepCapacity {
 public:
  explicit DeepCapacity(const Bvh& bvh) : bvh_(bvh) {}
  std::uint32_t get() {
    std::call_once(once_, [&] { value_ = static_cast<std::uint32_t>(tree_shape(bvh_).max_depth) + 1; });
    return value_;
  }

 private:
  const Bvh& bvh_;
  std::once_flag once_;
  std::uint32_t value_ = 0;
};

/// one(i, stack, capacity, counters) runs query i and returns its TraceStatus. Queries that
/// overflow the fixed stack run again with a deep one (their counters restart).
template <class Entry, class One>
void run_batch(const Bvh& bvh, std::size_t count, One&& one, QueryStats* stats) {
  BatchTotals totals;
  DeepCapacity deep_capacity(bvh);
  std::uint32_t* per_query = stats ? stats->nodes_per_query : nullptr;
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, count, 64), [&](const tbb::blocked_range<std::size_t>& r) {
    Entry stack[kStackCapacity];
    std::vector<Entry> deep;
    std::uint64_t nodes = 0, prims = 0;
    std::uint32_t max_nodes = 0;
    for (std::size_t i = r.begin(); i != r.end(); ++i) {
      TraceCounters c;
      if (one(i, stack, kStackCapacity, c) == TraceStatus::overflow) {
        if (deep.empty()) deep.resize(deep_capacity.get());
        c = {};
        one(i, deep.data(), static_cast<std::uint32_t>(deep.size()), c);
      }
      nodes += c.nodes;
      prims += c.prims;
      max_nodes = c.nodes > max_nodes ? c.nodes : max_nodes;
      if (per_query) per_query[i] = c.nodes;
    }
    totals.add(nodes, prims, max_nodes);
  });
  store_stats(stats, count, totals);
}

/// Reruns the listed queries on the CPU with a deep stack (after the device overflowed them).
template <class Entry, class One>
void rerun_deep(const Bvh& bvh, const std::vector<std::size_t>& which, One&& one, std::uint32_t* nodes_out,
                std::uint32_t* prims_out) {
  if (which.empty()) return;
  DeepCapacity deep_capacity(bvh);
  std::vector<Entry> deep(deep_capacity.get());
  for (const std::size_t i : which) {
    TraceCounters c;
    one(i, deep.data(), static_cast<std::uint32_t>(deep.size()), c);
    if (nodes_out) nodes_out[i] = c.nodes;
    if (prims_out) prims_out[i] = c.prims;
  }
}

/// Stats from per-query counters (the device path).
inline void stats_from_counts(QueryStats* stats, std::size_t count, const std::uint32_t* nodes,
                              const std::uint32_t* prims) {
  if (!stats) return;
  BatchTotals t;
  std::uint64_t n = 0, p = 0;
  std::uint32_t m = 0;
  for (std::size_t i = 0; i < count; ++i) {
    n += nodes[i];
    p += prims[i];
    m = nodes[i] > m ? nodes[i] : m;
    if (stats->nodes_per_query) stats->nodes_per_query[i] = nodes[i];
  }
  t.add(n, p, m);
  store_stats(stats, count, t);
}

}  // namespace hlbvh::query
