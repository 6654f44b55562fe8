// Queries on a built tree: closest-hit and any-hit rays, closest points, box overlaps.
// The rules (ties, NaN, watertightness, limits) are in docs/QUERIES.md.
#pragma once

#include <cstddef>
#include <cstdint>
#include <limits>
#include <type_traits>
#include <vector>

#include "hlbvh/bvh.hpp"
#include "hlbvh/input.hpp"
#include "hlbvh/options.hpp"

namespace hlbvh {

inline constexpr std::uint32_t kNoPrim = 0xffffffffu;

/// A ray: points origin + t * dir for t in [t_min, t_max]. `dir` need not be normalised (t is
/// then in units of |dir|). A ray with a NaN or infinite component in origin or dir, a zero dir,
/// or a NaN t_min / t_max misses everything.
struct Ray {
  float origin[3];
  float dir[3];
  float t_min = 0.0f;
  float t_max = std::numeric_limits<float>::infinity();
};

/// A closest hit. The hit point is (1 - u - v) * v0 + u * v1 + v * v2 of triangle `prim`.
/// A miss has t = +inf, prim = kNoPrim and u = v = 0.
struct RayHit {
  float t;
  std::uint32_t prim;
  float u, v;
};

/// The closest point of the mesh to a query point: `point` on triangle `prim`, with barycentrics
/// as in RayHit. Beyond max_distance (or for a NaN point): distance +inf, prim kNoPrim, point NaN.
struct ClosestPoint {
  float distance;
  std::uint32_t prim;
  float point[3];
  float u, v;
};

/// Totals of one batch, plus per-query node counts when `nodes_per_query` is set.
struct QueryStats {
  std::uint64_t queries = 0;
  std::uint64_t nodes_visited = 0;  ///< nodes entered (box hit and not pruned), the root included
  std::uint64_t prims_tested = 0;   ///< primitive tests (triangles or callback calls)
  std::uint32_t max_nodes_visited = 0;
  /// Optional output, set by the caller: `count` entries, nodes visited by each query.
  std::uint32_t* nodes_per_query = nullptr;
};

/// Where a batch runs. `Backend::cuda` uploads the tree, mesh and queries, runs there and
/// downloads the results (same answers as the CPU, bit for bit); it needs a library built with
/// CUDA and a device (else InvalidOption). `automatic` takes the GPU when cuda_available().
struct QueryOptions {
  Backend backend = Backend::cpu;
  int threads = 0;  ///< CPU worker threads; 0: all cores
};

/// Primitives whose box overlaps query box q are prims[offsets[q] .. offsets[q + 1]), ascending.
struct OverlapResult {
  std::vector<std::size_t> offsets;  ///< count + 1 entries
  std::vector<std::uint32_t> prims;
};

/// Closest hit of each ray: smallest t; among equal t the smallest primitive index. The tree
/// must have been built over `mesh` (triangle counts must match, else InvalidInput); an empty
/// tree gives all misses.
void intersect(const Bvh& bvh, const TriangleMeshView& mesh, const Ray* rays, std::size_t count, RayHit* out,
               QueryStats* stats = nullptr, const QueryOptions& options = {});

/// Any hit in [t_min, t_max]: out[i] = 1 when ray i hits some triangle, else 0.
void occluded(const Bvh& bvh, const TriangleMeshView& mesh, const Ray* rays, std::size_t count, std::uint8_t* out,
              QueryStats* stats = nullptr, const QueryOptions& options = {});

/// Closest point on the mesh within max_distance (>= 0, may be +inf; NaN or negative is
/// InvalidInput) of each of `count` points (x, y, z floats). Ties: smallest distance, then the
/// smallest primitive index.
void closest_points(const Bvh& bvh, const TriangleMeshView& mesh, const float* points, std::size_t count,
                    float max_distance, ClosestPoint* out, QueryStats* stats = nullptr,
                    const QueryOptions& options = {});

/// For each query box (lo, hi as x, y, z floats), the primitives whose box (for a triangle: the
/// min/max of its vertices) overlaps it, touching included. A NaN or inverted query box has none.
/// Runs on the CPU.
[[nodiscard]] OverlapResult overlaps(const Bvh& bvh, const TriangleMeshView& mesh, const float* box_lo,
                                     const float* box_hi, std::size_t count, const QueryOptions& options = {});
[[nodiscard]] OverlapResult overlaps(const Bvh& bvh, const BoxesView& boxes, const float* box_lo, const float* box_hi,
                                     std::size_t count, const QueryOptions& options = {});

// ---------------------------------------------------------------------------------------------
// Box-only trees (build_boxes): the same traversals with a user callback for the primitives.
// Callbacks run on the CPU, concurrently from several threads: they must be thread-safe.

namespace detail {
template <class R, class... A>
struct Callback {
  void* ctx;
  R (*fn)(void*, A...);
  R operator()(A... a) const { return fn(ctx, a...); }
};
template <class R, class F, class... A>
Callback<R, A...> make_callback(F& f) {
  return {static_cast<void*>(&f), [](void* c, A... a) -> R { return (*static_cast<F*>(c))(a...); }};
}
using RayPrimFn = Callback<float, std::size_t, std::uint32_t, float, float>;
using PointPrimFn = Callback<float, std::size_t, std::uint32_t>;
using BoxPrimFn = Callback<bool, std::size_t, std::uint32_t>;
void intersect_boxes(const Bvh&, const Ray*, std::size_t, RayHit*, RayPrimFn, QueryStats*, const QueryOptions&);
void occluded_boxes(const Bvh&, const Ray*, std::size_t, std::uint8_t*, RayPrimFn, QueryStats*, const QueryOptions&);
void nearest_boxes(const Bvh&, const float*, std::size_t, float, ClosestPoint*, PointPrimFn, QueryStats*,
                   const QueryOptions&);
OverlapResult overlaps_filtered(const Bvh&, const float*, const float*, std::size_t, BoxPrimFn, const QueryOptions&);
}  // namespace detail

/// Closest hit over a box tree. `hit(ray_index, prim, t_min, t_max)` returns the t of the ray's
/// hit with primitive `prim` when it lies in [t_min, t_max], any other value (NaN, +inf) for a
/// miss. Same tie rule as intersect(); u = v = 0 in the result.
template <class F>
void intersect_boxes(const Bvh& bvh, const Ray* rays, std::size_t count, RayHit* out, F&& hit,
                     QueryStats* stats = nullptr, const QueryOptions& options = {}) {
  using Fn = std::remove_reference_t<F>;
  detail::intersect_boxes(bvh, rays, count, out,
                          detail::make_callback<float, Fn, std::size_t, std::uint32_t, float, float>(hit), stats,
                          options);
}

/// Any hit over a box tree, with `hit` as for intersect_boxes.
template <class F>
void occluded_boxes(const Bvh& bvh, const Ray* rays, std::size_t count, std::uint8_t* out, F&& hit,
                    QueryStats* stats = nullptr, const QueryOptions& options = {}) {
  using Fn = std::remove_reference_t<F>;
  detail::occluded_boxes(bvh, rays, count, out,
                         detail::make_callback<float, Fn, std::size_t, std::uint32_t, float, float>(hit), stats,
                         options);
}

/// Nearest primitive of a box tree to each point within max_distance. `distance(point_index,
/// prim)` returns the distance to the primitive; it must not be smaller than the distance to the
/// primitive's box (the search prunes by box distance) by more than float rounding (a few ulps:
/// boxes are searched while within a relative 2^-18 of the best squared distance). `point`, u, v
/// of the result are NaN, 0, 0.
template <class F>
void nearest_boxes(const Bvh& bvh, const float* points, std::size_t count, float max_distance, ClosestPoint* out,
                   F&& distance, QueryStats* stats = nullptr, const QueryOptions& options = {}) {
  using Fn = std::remove_reference_t<F>;
  detail::nearest_boxes(bvh, points, count, max_distance, out,
                        detail::make_callback<float, Fn, std::size_t, std::uint32_t>(distance), stats, options);
}

/// Overlap candidates filtered by the caller: `keep(query_index, prim)` is called for every
/// primitive of every leaf whose box overlaps the query box; the primitives it keeps are listed.
template <class F>
[[nodiscard]] OverlapResult overlaps_filtered(const Bvh& bvh, const float* box_lo, const float* box_hi,
                                              std::size_t count, F&& keep, const QueryOptions& options = {}) {
  using Fn = std::remove_reference_t<F>;
  return detail::overlaps_filtered(bvh, box_lo, box_hi, count,
                                   detail::make_callback<bool, Fn, std::size_t, std::uint32_t>(keep), options);
}

}  // namespace hlbvh
