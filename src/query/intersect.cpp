// Ray batches: closest hit and any hit over triangle meshes (CPU or CUDA) and over box trees
// with a user callback (CPU).
#include <algorithm>
#include <cstdint>
#include <string>
#include <vector>

#include "hlbvh/query.hpp"
#include "query/cpu_batch.hpp"
#include "query/host_checks.hpp"
#include "query/ray_queries.hpp"
#if HLBVH_WITH_CUDA
#include "backend/cuda/cuda_queries_entry.hpp"
#endif

namespace hlbvh {

namespace {

constexpr const char* kIntersect = "intersect";
constexpr const char* kOccluded = "occluded";

// The answers for an empty tree: all misses, no node visited.
void empty_batch(std::size_t count, QueryStats* stats) {
  if (stats && stats->nodes_per_query) std::fill(stats->nodes_per_query, stats->nodes_per_query + count, 0u);
  query::store_stats(stats, count, query::BatchTotals{});
}

#if HLBVH_WITH_CUDA
// Device batch, then the overflowed queries on the CPU, then the stats.
template <class Entry, class Device, class One>
void device_batch(const Bvh& bvh, std::size_t count, QueryStats* stats, Device&& device, One&& one,
                  const pipeline::TriangleSource& src, const char* what) {
  std::vector<std::uint32_t> nodes(stats ? count : 0), prims(stats ? count : 0);
  cuda::QueryCounters counters{stats ? nodes.data() : nullptr, stats ? prims.data() : nullptr};
  const cuda::DeviceReport report = device(counters);
  std::uint32_t bad = report.bad;
  query::rerun_deep<Entry>(
      bvh, report.overflowed,
      [&](std::size_t i, Entry* s, std::uint32_t cap, query::TraceCounters& c) { return one(i, s, cap, c, &bad); },
      counters.nodes, counters.prims);
  if (bad != query::kNone) query::throw_bad_triangle(src, bad, what);
  query::stats_from_counts(stats, count, nodes.data(), prims.data());
}
#endif

/// An empty tree: every ray misses.
template <bool Any, class Out>
void fill_misses(Out* out, std::size_t count, QueryStats* stats) {
  for (std::size_t i = 0; i < count; ++i) {
    if constexpr (Any) {
      out[i] = 0;
    } else {
      out[i] = query::miss_hit();
    }
  }
  empty_batch(count, stats);
}

template <bool Any, class Out>
void ray_batch(const Bvh& bvh, const TriangleMeshView& mesh, const Ray* rays, std::size_t count, Out* out,
               QueryStats* stats, const QueryOptions& options) {
  const char* what = Any ? kOccluded : kIntersect;
  const pipeline::TriangleSource src = query::checked_mesh(bvh, mesh, what);
  query::check_array(rays, count, what, "rays");
  query::check_array(out, count, what, "out");
  const bool cuda = query::on_cuda(options);
  if (bvh.empty()) {
    fill_misses<Any>(out, count, stats);
    return;
  }
  const Node* nodes = bvh.nodes.data();
  const std::uint32_t* order = bvh.prim_order.data();
  auto one = [&](std::size_t i, query::RayStackEntry* stack, std::uint32_t cap, query::TraceCounters& c,
                 std::uint32_t* bad) {
    if constexpr (Any) {
      bool hit;
      const query::TraceStatus st = query::any_hit(nodes, order, src, rays[i], stack, cap, bad, hit, c);
      out[i] = hit ? 1 : 0;
      return st;
    } else {
      return query::closest_hit(nodes, order, src, rays[i], stack, cap, bad, out[i], c);
    }
  };
  if (cuda) {
#if HLBVH_WITH_CUDA
    device_batch<query::RayStackEntry>(
        bvh, count, stats,
        [&](cuda::QueryCounters counters) {
          if constexpr (Any) {
            return cuda::occluded_on_device(bvh, src, rays, count, out, counters);
          } else {
            return cuda::intersect_on_device(bvh, src, rays, count, out, counters);
          }
        },
        one, src, what);
#endif
    return;
  }
  std::uint32_t bad = query::kNone;
  query::with_threads(options.threads, [&] {
    query::run_batch<query::RayStackEntry>(
        bvh, count,
        [&](std::size_t i, query::RayStackEntry* s, std::uint32_t cap, query::TraceCounters& c) {
          return one(i, s, cap, c, &bad);
        },
        stats);
  });
  if (bad != query::kNone) query::throw_bad_triangle(src, bad, what);
}

// The user's primitive test as the traversal wants it.
struct CallbackRayTest {
  detail::RayPrimFn fn;
  std::size_t ray;
  bool operator()(std::uint32_t prim, float t_lo, float t_hi, query::TriangleHit& h) const {
    const float t = fn(ray, prim, t_lo, t_hi);
    if (!(t >= t_lo && t <= t_hi)) return false;
    h = {t, 0.0f, 0.0f};
    return true;
  }
};

template <bool Any, class Out>
void box_ray_batch(const Bvh& bvh, const Ray* rays, std::size_t count, Out* out, detail::RayPrimFn fn,
                   QueryStats* stats, const QueryOptions& options) {
  const char* what = Any ? "occluded_boxes" : "intersect_boxes";
  query::check_array(rays, count, what, "rays");
  query::check_array(out, count, what, "out");
  if (options.backend == Backend::cuda) throw InvalidOption(std::string(what) + ": callbacks run on the CPU only");
  if (bvh.empty()) {
    fill_misses<Any>(out, count, stats);
    return;
  }
  query::with_threads(options.threads, [&] {
    query::run_batch<query::RayStackEntry>(
        bvh, count,
        [&](std::size_t i, query::RayStackEntry* stack, std::uint32_t cap, query::TraceCounters& c) {
          query::TraceRay r;
          CallbackRayTest test{fn, i};
          if constexpr (Any) {
            out[i] = 0;
            if (!query::usable_ray(rays[i], r)) return query::TraceStatus::done;
            bool hit;
            const auto st = query::trace_any(bvh.nodes.data(), bvh.prim_order.data(), r, stack, cap, test, hit, c);
            out[i] = hit ? 1 : 0;
            return st;
          } else {
            out[i] = query::miss_hit();
            if (!query::usable_ray(rays[i], r)) return query::TraceStatus::done;
            query::ClosestHit best;
            const auto st = query::trace_closest(bvh.nodes.data(), bvh.prim_order.data(), r, stack, cap, test, best, c);
            if (st == query::TraceStatus::done && best.prim != query::kNone) out[i] = {best.t, best.prim, 0.0f, 0.0f};
            return st;
          }
        },
        stats);
  });
}

}  // namespace

void intersect(const Bvh& bvh, const TriangleMeshView& mesh, const Ray* rays, std::size_t count, RayHit* out,
               QueryStats* stats, const QueryOptions& options) {
  ray_batch<false>(bvh, mesh, rays, count, out, stats, options);
}

void occluded(const Bvh& bvh, const TriangleMeshView& mesh, const Ray* rays, std::size_t count, std::uint8_t* out,
              QueryStats* stats, const QueryOptions& options) {
  ray_batch<true>(bvh, mesh, rays, count, out, stats, options);
}

namespace detail {

void intersect_boxes(const Bvh& bvh, const Ray* rays, std::size_t count, RayHit* out, RayPrimFn fn, QueryStats* stats,
                     const QueryOptions& options) {
  box_ray_batch<false>(bvh, rays, count, out, fn, stats, options);
}

void occluded_boxes(const Bvh& bvh, const Ray* rays, std::size_t count, std::uint8_t* out, RayPrimFn fn,
                    QueryStats* stats, const QueryOptions& options) {
  box_ray_batch<true>(bvh, rays, count, out, fn, stats, options);
}

}  // namespace detail

}  // namespace hlbvh
