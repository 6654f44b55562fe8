// Box-overlap batches as CSR lists, in two passes over the tree: count per query, exclusive scan,
// fill. Each list is sorted, so the answer does not depend on the tree.
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cstdint>
#include <string>
#include <vector>

#include "hlbvh/query.hpp"
#include "query/cpu_batch.hpp"
#include "query/host_checks.hpp"
#include "query/mesh_triangles.hpp"
#include "query/overlap.hpp"

namespace hlbvh {

namespace {

// keep(query, prim) decides each candidate of a leaf that overlaps the query box.
template <class Keep>
OverlapResult overlap_batch(const Bvh& bvh, const float* lo, const float* hi, std::size_t count, Keep&& keep,
                            const QueryOptions& options, const char* what) {
  query::check_array(lo, count, what, "box_lo");
  query::check_array(hi, count, what, "box_hi");
  if (options.backend == Backend::cuda) throw InvalidOption(std::string(what) + ": overlaps run on the CPU only");
  query::check_threads(options.threads);
  OverlapResult result;
  result.offsets.assign(count + 1, 0);
  if (bvh.empty() || count == 0) return result;

  // visit(i, prim) for each kept primitive of query i; rerun with a deep stack if needed.
  auto each = [&](std::size_t i, auto&& visit, std::uint32_t* stack, std::uint32_t cap, query::TraceCounters& c) {
    auto filter = [&](std::uint32_t prim) {
      if (keep(i, prim)) visit(prim);
    };
    return query::trace_overlap(bvh.nodes.data(), bvh.prim_order.data(), lo + 3 * i, hi + 3 * i, stack, cap, filter, c);
  };
  std::size_t* offsets = result.offsets.data();
  query::with_threads(options.threads, [&] {
    query::run_batch<std::uint32_t>(
        bvh, count,
        [&](std::size_t i, std::uint32_t* stack, std::uint32_t cap, query::TraceCounters& c) {
          std::size_t n = 0;
          const auto st = each(
              i, [&](std::uint32_t) { ++n; }, stack, cap, c);
          offsets[i + 1] = n;  // a rerun after an overflow starts over
          return st;
        },
        nullptr);
  });
  for (std::size_t i = 0; i < count; ++i) offsets[i + 1] += offsets[i];
  result.prims.resize(offsets[count]);
  std::uint32_t* prims = result.prims.data();
  query::with_threads(options.threads, [&] {
    query::run_batch<std::uint32_t>(
        bvh, count,
        [&](std::size_t i, std::uint32_t* stack, std::uint32_t cap, query::TraceCounters& c) {
          std::size_t at = offsets[i];
          const auto st = each(
              i, [&](std::uint32_t prim) { prims[at++] = prim; }, stack, cap, c);
          if (st == query::TraceStatus::done) std::sort(prims + offsets[i], prims + offsets[i + 1]);
          return st;
        },
        nullptr);
  });
  return result;
}

}  // namespace

OverlapResult overlaps(const Bvh& bvh, const TriangleMeshView& mesh, const float* box_lo, const float* box_hi,
                       std::size_t count, const QueryOptions& options) {
  constexpr const char* what = "overlaps";
  const pipeline::TriangleSource src = query::checked_mesh(bvh, mesh, what);
  std::uint32_t bad = query::kNone;
  OverlapResult r = overlap_batch(
      bvh, box_lo, box_hi, count,
      [&](std::size_t i, std::uint32_t prim) {
        core::Aabb b;
        if (prim >= src.count || !src.indices_ok(prim)) {
          query::report_bad(&bad, prim);
          return false;
        }
        // A triangle made invalid since the build (a NaN vertex) overlaps nothing, as rays
        // and closest points skip it.
        if (!src.box(prim, b)) return false;
        const float blo[3] = {b.lo.x, b.lo.y, b.lo.z}, bhi[3] = {b.hi.x, b.hi.y, b.hi.z};
        return query::boxes_overlap(blo, bhi, box_lo + 3 * i, box_hi + 3 * i);
      },
      options, what);
  if (bad != query::kNone) query::throw_bad_triangle(src, bad, what);
  return r;
}

OverlapResult overlaps(const Bvh& bvh, const BoxesView& boxes, const float* box_lo, const float* box_hi,
                       std::size_t count, const QueryOptions& options) {
  constexpr const char* what = "overlaps";
  const pipeline::BoxSource src = query::checked_boxes(bvh, boxes, what);
  std::uint32_t bad = query::kNone;
  OverlapResult r = overlap_batch(
      bvh, box_lo, box_hi, count,
      [&](std::size_t i, std::uint32_t prim) {
        if (prim >= src.count) {
          query::report_bad(&bad, prim);
          return false;
        }
        return query::boxes_overlap(src.lo + 3 * prim, src.hi + 3 * prim, box_lo + 3 * i, box_hi + 3 * i);
      },
      options, what);
  if (bad != query::kNone) query::throw_bad_box(src, bad, what);
  return r;
}

namespace detail {

OverlapResult overlaps_filtered(const Bvh& bvh, const float* box_lo, const float* box_hi, std::size_t count,
                                BoxPrimFn keep, const QueryOptions& options) {
  return overlap_batch(
      bvh, box_lo, box_hi, count, [&](std::size_t i, std::uint32_t prim) { return keep(i, prim); }, options,
      "overlaps_filtered");
}

}  // namespace detail

}  // namespace hlbvh
