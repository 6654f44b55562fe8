// Stage 1, prepare: primitive boxes, exclusion of invalid primitives, scene and centroid bounds.
#pragma once

#include <cstdint>
#include <type_traits>

#include "core/cpu_features.hpp"
#include "core/prefetch.hpp"
#include "core/refs.hpp"
#include "core/sweep_box.hpp"
#include "pipeline/build_state.hpp"
#include "pipeline/primitive_source.hpp"

namespace hlbvh::pipeline {

/// What one pass over the input learns: bounds of the valid boxes and of their centroids, how
/// many are valid, and the first primitive with an index out of range. Boxes are in the form of
/// the backend's `Sweep` (SSE registers on the host: a merge is two instructions).
template <class Box>
struct PrepareSummary {
  Box box;
  Box cbox;
  std::uint32_t valid;
  std::uint32_t first_bad;
};

template <class Sweep>
HLBVH_HD inline PrepareSummary<typename Sweep::Box> merge_summaries(const PrepareSummary<typename Sweep::Box>& a,
                                                                   const PrepareSummary<typename Sweep::Box>& b) {
  return {Sweep::merge(a.box, b.box), Sweep::merge(a.cbox, b.cbox), a.valid + b.valid,
          a.first_bad < b.first_bad ? a.first_bad : b.first_bad};
}

/// What the prepare pass finds for one primitive.
enum class PrimStatus : std::uint32_t { ok, non_finite, bad_index };

/// Primitive i's status; unless its indices are out of range, its box is stored and returned in
/// `Sweep`'s form.
template <class Sweep, class Src>
HLBVH_HD inline PrimStatus prepare_box(const Src& src, std::uint32_t i, core::Aabb& stored,
                                       typename Sweep::Box& out) {
  if (!src.indices_ok(i)) return PrimStatus::bad_index;
  return src.template box_as<Sweep>(i, stored, out) ? PrimStatus::ok : PrimStatus::non_finite;
}

/// Adds primitives [b, e) to `r`, writing their boxes: any source, any backend.
template <class Sweep, class Src>
HLBVH_HD inline void summarize_range(const Src& src, std::uint32_t b, std::uint32_t e, core::Aabb* boxes,
                                     PrepareSummary<typename Sweep::Box>& r) {
  for (std::uint32_t i = b; i < e; ++i) {
    typename Sweep::Box box;
    const PrimStatus st = prepare_box<Sweep>(src, i, boxes[i], box);
    if (st == PrimStatus::ok) {
      r.box = Sweep::merge(r.box, box);
      r.cbox = Sweep::merge(r.cbox, Sweep::centroid_point(box));
      ++r.valid;
    } else if (st == PrimStatus::bad_index && i < r.first_bad) {
      r.first_bad = i;
    }
  }
}

#if HLBVH_SIMD_SWEEP
/// How many triangles ahead the host's loop prefetches the vertices of a mesh whose vertices
/// are scattered (TriangleSource::scattered_vertices): 32 took 8-10% off prepare on the robot
/// and fg_hawaii against 16 (docs/PERFORMANCE.md, change 87); 64 was no better.
inline constexpr std::uint32_t kVertexPrefetchAhead = 32;

/// The host's form for triangles, which dominates the pass: a loop that assumes every vertex
/// finite and every index in range, keeping the bounds in registers and a sum of p - p over the
/// vertices (NaN once any coordinate is not finite); the chunk is redone by summarize_range when
/// that sum is NaN, and summarize_range takes over at a triangle whose largest index is the last
/// vertex (the 16-byte loads need one more) or out of range. The same boxes and bounds.
/// `kAhead` > 0: the vertices of the triangle kAhead on are prefetched, so that their misses
/// overlap (an index past the input is not read; a prefetch of any address is harmless). It
/// pays where vertices are scattered (robot prepare 1.59 -> 1.07 ms at 2 threads) and costs
/// where they follow the triangles (cocoa 1.77 -> 2.02 ms), hence the choice per mesh.
template <bool kIndexed, std::uint32_t kAhead>
inline void summarize_triangles(const TriangleSource& source, std::uint32_t b, std::uint32_t e, core::Aabb* boxes,
                                PrepareSummary<core::SimdSweep::Box>& r) {
  using Sweep = core::SimdSweep;
  // A local copy: the box stores could alias the caller's source, whose vertex pointer was
  // reloaded for every triangle.
  const TriangleSource src = source;
  Sweep::Box box = Sweep::empty(), cbox = Sweep::empty();
  __m128 not_finite = _mm_setzero_ps();
  // From this index on a triangle leaves the loop: the last vertex (no 16-byte load) or out of
  // range (an index may be anything, 2^32 - 1 included, so no "+ 1" on it).
  const std::uint32_t last = src.num_vertices == 0 ? 0u : src.num_vertices - 1;
  const std::uint32_t ahead_end = src.count > kAhead ? src.count - kAhead : 0u;
  std::uint32_t i = b;
  for (; i < e; ++i) {
    if (kAhead > 0 && i < ahead_end) {
      const std::uint32_t* f = src.indices + 3 * (i + kAhead);
      for (int k = 0; k < 3; ++k)
        core::prefetch(src.vertices + 3 * std::size_t{f[k]});
    }
    const std::uint32_t v0 = kIndexed ? src.indices[3 * i] : 3 * i;
    const std::uint32_t v1 = kIndexed ? src.indices[3 * i + 1] : 3 * i + 1;
    const std::uint32_t v2 = kIndexed ? src.indices[3 * i + 2] : 3 * i + 2;
    const std::uint32_t top = v0 > v1 ? (v0 > v2 ? v0 : v2) : (v1 > v2 ? v1 : v2);
    if (top >= last) break;
    const __m128 p = src.wide_vertex(v0), q = src.wide_vertex(v1), t = src.wide_vertex(v2);
    not_finite = _mm_add_ps(not_finite, TriangleSource::non_finite_lanes(p, q, t));
    const Sweep::Box tri = TriangleSource::simd_box(p, q, t);
    Sweep::store(boxes + i, tri);
    box = Sweep::merge(box, tri);
    cbox = Sweep::merge(cbox, Sweep::centroid_point(tri));
  }
  if (!TriangleSource::all_finite(not_finite)) {
    summarize_range<Sweep>(src, b, e, boxes, r);  // a coordinate is not finite: the careful way
    return;
  }
  r.box = Sweep::merge(r.box, box);
  r.cbox = Sweep::merge(r.cbox, cbox);
  r.valid += i - b;
  summarize_range<Sweep>(src, i, e, boxes, r);
}

/// The host's triangle loop for the source: vertices prefetched when `scattered`.
inline void summarize_triangles_any(const TriangleSource& src, std::uint32_t b, std::uint32_t e, core::Aabb* boxes,
                                    PrepareSummary<core::SimdSweep::Box>& r, bool scattered) {
  if (!src.indices)
    summarize_triangles<false, 0>(src, b, e, boxes, r);
  else if (scattered)
    summarize_triangles<true, kVertexPrefetchAhead>(src, b, e, boxes, r);
  else
    summarize_triangles<true, 0>(src, b, e, boxes, r);
}

#if HLBVH_CPU_FEATURES
#define HLBVH_AVX_PREPARE 1
/// summarize_triangles_any compiled for AVX (backend/cpu/prepare_avx.cpp): the same SSE
/// operations in their three-operand VEX forms, which spare the register copies of the
/// two-operand ones. Only where the CPU has AVX (core::cpu_has_avx).
void summarize_triangles_avx(const TriangleSource& src, std::uint32_t b, std::uint32_t e, core::Aabb* boxes,
                             PrepareSummary<core::SimdSweep::Box>& r, bool scattered);
#endif
#endif

/// Adds primitives [b, e) to `r`: the host's triangle loop where it applies, prefetching
/// vertices when `scattered`.
template <class Sweep, class Src>
HLBVH_HD inline void summarize(const Src& src, std::uint32_t b, std::uint32_t e, core::Aabb* boxes,
                               PrepareSummary<typename Sweep::Box>& r, bool scattered) {
#if HLBVH_SIMD_SWEEP
  if constexpr (std::is_same_v<Sweep, core::SimdSweep> && std::is_same_v<Src, TriangleSource>) {
#if HLBVH_AVX_PREPARE
    if (core::cpu_has_avx()) {
      summarize_triangles_avx(src, b, e, boxes, r, scattered);
      return;
    }
#endif
    summarize_triangles_any(src, b, e, boxes, r, scattered);
    return;
  }
#endif
  (void)scattered;
  summarize_range<Sweep>(src, b, e, boxes, r);
}

/// Whether the host loop should prefetch the source's vertices (any other source or backend:
/// no). Host memory only.
template <class Sweep, class Src>
bool prefetch_vertices(const Src& src) {
#if HLBVH_SIMD_SWEEP
  if constexpr (std::is_same_v<Sweep, core::SimdSweep> && std::is_same_v<Src, TriangleSource>)
    return src.scattered_vertices();
#endif
  (void)src;
  return false;
}

/// Returns the first primitive with an index out of range, or kInvalid. Primitives with a
/// non-finite coordinate (or an inverted box) are excluded; the sources make -0 +0 so bounds are
/// exact.
template <class B, class Key, class Src>
std::uint32_t prepare(B& be, const Src& src, BuildState<B, Key>& s) {
  const std::uint32_t m = src.count;
  s.input_count = m;
  auto boxes = be.template alloc<core::Aabb>(m);
  core::Aabb* bx = boxes.data();

  // Step: one pass writes each box and reduces the bounds and the valid count (the backends
  // run the map exactly once per index, so it may write). A map call covers a chunk of
  // primitives (the backend's kPrepareChunk: on the host a loop that keeps the bounds in
  // registers, on a device one primitive per thread).
  using Sweep = typename B::Sweep;
  using Summary = PrepareSummary<typename Sweep::Box>;
  constexpr std::uint32_t K = B::kPrepareChunk;
  const Summary none{Sweep::empty(), Sweep::empty(), 0u, core::kInvalid};
  const bool scattered = prefetch_vertices<Sweep>(src);
  const Summary sum = be.reduce(
      m / K + (m % K != 0 ? 1u : 0u), none,
      [=] HLBVH_LAMBDA(std::uint32_t chunk) {
        Summary r = none;
        summarize<Sweep>(src, chunk * K, m - chunk * K < K ? m : chunk * K + K, bx, r, scattered);
        return r;
      },
      [] HLBVH_LAMBDA(const Summary& a, const Summary& b) { return merge_summaries<Sweep>(a, b); },
      B::kPrepareGrain);
  if (sum.first_bad != core::kInvalid) return sum.first_bad;

  // Step: compact the valid primitives (skipped when none is excluded, the common case).
  s.n = sum.valid;
  if (s.n == m) {
    s.boxes = std::move(boxes);
  } else {
    // Which primitives are valid, found again (the box alone cannot say: min/max drop a NaN).
    auto valid = be.template alloc<std::uint32_t>(m);
    std::uint32_t* ok = valid.data();
    be.for_each(m, [=] HLBVH_LAMBDA(std::uint32_t i) {
      core::Aabb stored;
      typename Sweep::Box b;
      ok[i] = prepare_box<Sweep>(src, i, stored, b) == PrimStatus::ok ? 1u : 0u;
    });
    auto slot = be.template alloc<std::uint32_t>(m);
    be.exclusive_scan(ok, slot.data(), m);
    s.boxes = be.template alloc<core::Aabb>(s.n);
    s.orig = be.template alloc<std::uint32_t>(s.n);
    core::Aabb* cb = s.boxes.data();
    std::uint32_t* orig = s.orig.data();
    const std::uint32_t* sl = slot.data();
    be.for_each(m, [=] HLBVH_LAMBDA(std::uint32_t i) {
      if (ok[i]) {
        cb[sl[i]] = bx[i];
        orig[sl[i]] = i;
      }
    });
  }
  s.scene = Sweep::aabb(sum.box);
  s.centroid_bounds = Sweep::aabb(sum.cbox);
  s.area_scale = core::make_area_scale(s.scene);
  return core::kInvalid;
}

}  // namespace hlbvh::pipeline
