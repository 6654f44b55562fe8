// Closest-point batches: over triangle meshes (CPU or CUDA) and over box trees with a user
// distance callback (CPU).
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

#include "hlbvh/query.hpp"
#include "query/cpu_batch.hpp"
#include "query/host_checks.hpp"
#include "query/point_queries.hpp"
#if HLBVH_WITH_CUDA
#include "backend/cuda/cuda_queries_entry.hpp"
#endif

namespace hlbvh {

namespace {

void check_max_distance(float max_distance, const char* what) {
  if (!(max_distance >= 0.0f))
    throw InvalidInput(std::string(what) + ": max_distance must be >= 0 (or +inf), got " +
                       std::to_string(max_distance));
}

void all_none(ClosestPoint* out, std::size_t count, QueryStats* stats) {
  std::fill(out, out + count, query::no_point());
  if (stats && stats->nodes_per_query) std::fill(stats->nodes_per_query, stats->nodes_per_query + count, 0u);
  query::store_stats(stats, count, query::BatchTotals{});
}

// The user's distance as the traversal wants it: only the distance is known.
struct CallbackPointTest {
  // A float distance lies up to half an ulp below the exact one (2^-23 relative in d^2), and a
  // user's float arithmetic adds a few ulps more: a box is searched while within 2^-18.
  static constexpr double kRelativeSlack = 0x1p-18;
  detail::PointPrimFn fn;
  std::size_t point;
  bool operator()(std::uint32_t prim, query::PointOnTriangle& q) const {
    const float d = fn(point, prim);
    if (!(d >= 0.0f)) return false;  // NaN or negative: not a candidate
    q = {{0.0, 0.0, 0.0}, double(d) * double(d), 0.0, 0.0};
    return true;
  }
};

}  // namespace

void closest_points(const Bvh& bvh, const TriangleMeshView& mesh, const float* points, std::size_t count,
                    float max_distance, ClosestPoint* out, QueryStats* stats, const QueryOptions& options) {
  constexpr const char* what = "closest_points";
  const pipeline::TriangleSource src = query::checked_mesh(bvh, mesh, what);
  query::check_array(points, count, what, "points");
  query::check_array(out, count, what, "out");
  check_max_distance(max_distance, what);
  const bool cuda = query::on_cuda(options);
  if (bvh.empty()) return all_none(out, count, stats);
  const Node* nodes = bvh.nodes.data();
  const std::uint32_t* order = bvh.prim_order.data();
  auto one = [&](std::size_t i, query::PointStackEntry* stack, std::uint32_t cap, query::TraceCounters& c,
                 std::uint32_t* bad) {
    return query::closest_point(nodes, order, src, points + 3 * i, max_distance, stack, cap, bad, out[i], c);
  };
  std::uint32_t bad = query::kNone;
  if (cuda) {
#if HLBVH_WITH_CUDA
    std::vector<std::uint32_t> n(stats ? count : 0), p(stats ? count : 0);
    const cuda::QueryCounters counters{stats ? n.data() : nullptr, stats ? p.data() : nullptr};
    const cuda::DeviceReport report =
        cuda::closest_points_on_device(bvh, src, points, count, max_distance, out, counters);
    bad = report.bad;
    query::rerun_deep<query::PointStackEntry>(
        bvh, report.overflowed,
        [&](std::size_t i, query::PointStackEntry* s, std::uint32_t cap, query::TraceCounters& c) {
          return one(i, s, cap, c, &bad);
        },
        counters.nodes, counters.prims);
    if (bad != query::kNone) query::throw_bad_triangle(src, bad, what);
    query::stats_from_counts(stats, count, n.data(), p.data());
#endif
    return;
  }
  query::with_threads(options.threads, [&] {
    query::run_batch<query::PointStackEntry>(
        bvh, count,
        [&](std::size_t i, query::PointStackEntry* s, std::uint32_t cap, query::TraceCounters& c) {
          return one(i, s, cap, c, &bad);
        },
        stats);
  });
  if (bad != query::kNone) query::throw_bad_triangle(src, bad, what);
}

namespace detail {

void nearest_boxes(const Bvh& bvh, const float* points, std::size_t count, float max_distance, ClosestPoint* out,
                   PointPrimFn fn, QueryStats* stats, const QueryOptions& options) {
  constexpr const char* what = "nearest_boxes";
  query::check_array(points, count, what, "points");
  query::check_array(out, count, what, "out");
  check_max_distance(max_distance, what);
  const double bound_d2 = query::search_bound_d2(max_distance);
  if (options.backend == Backend::cuda) throw InvalidOption(std::string(what) + ": callbacks run on the CPU only");
  if (bvh.empty()) return all_none(out, count, stats);
  query::with_threads(options.threads, [&] {
    query::run_batch<query::PointStackEntry>(
        bvh, count,
        [&](std::size_t i, query::PointStackEntry* stack, std::uint32_t cap, query::TraceCounters& c) {
          out[i] = query::no_point();
          const float* p = points + 3 * i;
          if (!query::usable_point(p)) return query::TraceStatus::done;
          CallbackPointTest test{fn, i};
          query::NearestHit best;
          const auto st =
              query::trace_nearest(bvh.nodes.data(), bvh.prim_order.data(), p, bound_d2, stack, cap, test, best, c);
          if (st == query::TraceStatus::done && best.prim != query::kNone &&
              float(std::sqrt(best.d2)) <= max_distance) {
            out[i].distance = float(std::sqrt(best.d2));
            out[i].prim = best.prim;
          }
          return st;
        },
        stats);
  });
}

}  // namespace detail

}  // namespace hlbvh
