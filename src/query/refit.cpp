// Refit on the CPU. In depth-first preorder a subtree is a contiguous index range and children
// have larger indices than their parent, so walking a range backwards visits children first.
// The tree is cut into subtrees of at most `grain` nodes, refit in parallel, each backwards;
// then the few nodes above the cut, backwards too. No parent links, no atomics, sequential
// memory access within a chunk. The CUDA backend schedules the same per-node steps bottom-up.
#include "hlbvh/refit.hpp"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cstdint>
#include <string>
#include <vector>

#include "query/cpu_batch.hpp"
#include "query/host_checks.hpp"
#include "query/refit_nodes.hpp"
#if HLBVH_WITH_CUDA
#include "backend/cuda/cuda_queries_entry.hpp"
#endif

namespace hlbvh {

namespace {

struct Range {
  std::uint32_t begin, end;  // the subtree of node `begin` is [begin, end)
};

[[noreturn]] void bad_layout(std::uint32_t node) {
  throw InvalidInput("refit: node " + std::to_string(node) +
                     " breaks the depth-first layout of docs/FORMAT.md (check the tree with validate)");
}

// Subtrees of at most `grain` nodes (or single leaves) and, in preorder, the nodes above them.
void cut(const OutputVector<Node>& nodes, std::uint32_t grain, std::vector<Range>& chunks,
         std::vector<std::uint32_t>& top) {
  std::vector<Range> todo{{0, static_cast<std::uint32_t>(nodes.size())}};
  while (!todo.empty()) {
    const Range r = todo.back();
    todo.pop_back();
    const Node& n = nodes[r.begin];
    if (r.end - r.begin <= grain || is_leaf(n)) {
      chunks.push_back(r);
      continue;
    }
    const std::uint32_t b = right_child(n);
    if (left_child(n) != r.begin + 1 || b <= r.begin + 1 || b >= r.end) bad_layout(r.begin);
    top.push_back(r.begin);
    todo.push_back({b, r.end});
    todo.push_back({r.begin + 1, b});
  }
  std::sort(top.begin(), top.end());
}

#if HLBVH_WITH_CUDA
// The layout checks of the CPU pass, for the device path (which must not follow a bad index).
void check_layout(const Bvh& bvh) {
  const auto n = static_cast<std::uint32_t>(bvh.nodes.size());
  const auto slots = static_cast<std::uint32_t>(bvh.prim_order.size());
  for (std::uint32_t i = 0; i < n; ++i) {
    const Node& node = bvh.nodes[i];
    const bool ok = is_leaf(node) ? leaf_count(node) > 0 && leaf_first(node) <= slots &&
                                        leaf_count(node) <= slots - leaf_first(node)
                                  : left_child(node) == i + 1 && right_child(node) > i + 1 && right_child(node) < n;
    if (!ok) bad_layout(i);
  }
}
#endif

template <class Src>
std::uint32_t refit_on_cpu(Bvh& bvh, const Src& src, int threads) {
  const auto n = static_cast<std::uint32_t>(bvh.nodes.size());
  Node* nodes = bvh.nodes.data();
  const std::uint32_t* order = bvh.prim_order.data();
  const auto slots = static_cast<std::uint32_t>(bvh.prim_order.size());
  std::uint32_t bad = query::kNone;
  std::uint32_t bad_node = query::kNone;

  std::vector<Range> chunks;
  std::vector<std::uint32_t> top;
  cut(bvh.nodes, std::max<std::uint32_t>(4096, n / 64), chunks, top);
  query::with_threads(threads, [&] {
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, chunks.size(), 1), [&](const auto& r) {
      for (std::size_t c = r.begin(); c != r.end(); ++c) {
        const Range range = chunks[c];
        for (std::uint32_t i = range.end; i-- > range.begin;) {
          Node& node = nodes[i];
          if (is_leaf(node)) {
            if (leaf_count(node) == 0 || leaf_first(node) > slots || leaf_count(node) > slots - leaf_first(node)) {
              core::atomic_min(&bad_node, i);
              continue;
            }
            const std::uint32_t p = query::refit_leaf(node, order, src);
            if (p != query::kNone) query::report_bad(&bad, p);
          } else {
            const std::uint32_t b = right_child(node);
            if (left_child(node) != i + 1 || b <= i + 1 || b >= range.end) {
              core::atomic_min(&bad_node, i);
              continue;
            }
            query::refit_inner(node, nodes[i + 1], nodes[b]);
          }
        }
      }
    });
  });
  if (bad_node != query::kNone) bad_layout(bad_node);
  for (std::size_t k = top.size(); k-- > 0;) {
    const std::uint32_t i = top[k];
    query::refit_inner(nodes[i], nodes[i + 1], nodes[right_child(nodes[i])]);
  }
  return bad;
}

/// A primitive the build excluded (NaN/Inf) that the new input makes valid cannot join the tree:
/// the refit would keep it out silently, every query would miss it, and validate() would fail.
/// Checked before any box changes, only when the build excluded some.
template <class Src>
void check_no_excluded_became_valid(const Bvh& bvh, const Src& src, const char* what, const char* kind) {
  if (bvh.prim_order.size() >= src.count) return;
  std::vector<std::uint8_t> in_tree(src.count, 0);
  for (const std::uint32_t p : bvh.prim_order) in_tree[p] = 1;
  for (std::uint32_t p = 0; p < src.count; ++p) {
    core::Aabb box;
    if (!in_tree[p] && src.indices_ok(p) && src.box(p, box))
      throw InvalidInput(std::string(what) + ": " + kind + " " + std::to_string(p) +
                         " was excluded by the build (NaN/Inf) but is valid now; a refit cannot add it (rebuild)");
  }
}

template <class Src, class Throw>
void refit_any(Bvh& bvh, const Src& src, const QueryOptions& options, Throw&& throw_bad) {
  const bool cuda = query::on_cuda(options);
  if (bvh.empty()) return;
  std::uint32_t bad = query::kNone;
  if (cuda) {
#if HLBVH_WITH_CUDA
    check_layout(bvh);
    bad = cuda::refit_on_device(bvh, src);
#endif
  } else {
    bad = refit_on_cpu(bvh, src, options.threads);
  }
  if (bad != query::kNone) throw_bad(bad);
}

}  // namespace

void refit(Bvh& bvh, const TriangleMeshView& new_mesh, const QueryOptions& options) {
  const pipeline::TriangleSource src = query::checked_mesh(bvh, new_mesh, "refit");
  check_no_excluded_became_valid(bvh, src, "refit", "triangle");
  refit_any(bvh, src, options, [&](std::uint32_t p) { query::throw_bad_triangle(src, p, "refit"); });
}

void refit_boxes(Bvh& bvh, const BoxesView& new_boxes, const QueryOptions& options) {
  const pipeline::BoxSource src = query::checked_boxes(bvh, new_boxes, "refit_boxes");
  check_no_excluded_became_valid(bvh, src, "refit_boxes", "box");
  refit_any(bvh, src, options, [&](std::uint32_t p) { query::throw_bad_box(src, p, "refit_boxes"); });
}

}  // namespace hlbvh
