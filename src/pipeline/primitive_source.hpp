// Where primitive boxes come from: triangles (indexed or soup) or user boxes. Host and device.
#pragma once

#include <cstdint>
#include <type_traits>

#include "core/aabb.hpp"
#include "core/sweep_box.hpp"  // HLBVH_SIMD_SWEEP: SSE on the host

namespace hlbvh::pipeline {

/// Triangles; `indices` null means a soup (triangle i = vertices 3i..3i+2).
struct TriangleSource {
  const float* vertices;
  std::uint32_t num_vertices;
  const std::uint32_t* indices;
  std::uint32_t count;

  /// False when an index is out of range; then `box` must not be called.
  HLBVH_HD bool indices_ok(std::uint32_t i) const {
    if (!indices) return true;
    return indices[3 * i] < num_vertices && indices[3 * i + 1] < num_vertices &&
           indices[3 * i + 2] < num_vertices;
  }
  HLBVH_HD core::Vec3 vertex(std::uint32_t v) const {
    const float* p = vertices + 3 * std::size_t{v};
    return {p[0], p[1], p[2]};
  }
  /// The box (-0 made +0, so that bounds are exact whatever the merge order), and whether every
  /// coordinate is finite.
  HLBVH_HD bool box(std::uint32_t i, core::Aabb& out) const {
#if HLBVH_SIMD_SWEEP
    core::SimdSweep::Box b;
    const bool finite = simd_box(i, b);
    core::SimdSweep::store(&out, b);
    return finite;
#else
    const std::uint32_t a = indices ? indices[3 * i] : 3 * i;
    const std::uint32_t b = indices ? indices[3 * i + 1] : 3 * i + 1;
    const std::uint32_t c = indices ? indices[3 * i + 2] : 3 * i + 2;
    const core::Vec3 p = vertex(a), q = vertex(b), r = vertex(c);
    const bool finite = core::is_finite(p.x) && core::is_finite(p.y) && core::is_finite(p.z) &&
                        core::is_finite(q.x) && core::is_finite(q.y) && core::is_finite(q.z) &&
                        core::is_finite(r.x) && core::is_finite(r.y) && core::is_finite(r.z);
    out.lo = core::canonical_zero(core::min3(p, core::min3(q, r)));
    out.hi = core::canonical_zero(core::max3(p, core::max3(q, r)));
    return finite;
#endif
  }

  /// The same box, also in `Sweep`'s form (on the host, SSE registers that need no reload).
  template <class Sweep>
  HLBVH_HD bool box_as(std::uint32_t i, core::Aabb& stored, typename Sweep::Box& out) const {
#if HLBVH_SIMD_SWEEP
    if constexpr (std::is_same_v<Sweep, core::SimdSweep>) {
      const bool finite = simd_box(i, out);
      core::SimdSweep::store(&stored, out);
      return finite;
    }
#endif
    const bool finite = box(i, stored);
    out = Sweep::load(stored);
    return finite;
  }

  /// Whether consecutive triangles' first vertices often lie far apart in memory, from a sample
  /// of 1024 neighbour pairs in 16 runs across the triangles: over a quarter of them more than
  /// 32 vertices (six cache lines) apart. Meshes written in an order of their own (the shipped
  /// bunny 76%, fg_hawaii and the robot 53%) are far from those whose vertices follow their
  /// triangles (samurai_monastery 14%, the cocoa temple 8%, generated grids 0%). Reads indices
  /// only, so any index is fine.
  bool scattered_vertices() const {
    if (!indices || count < 2) return false;
    constexpr std::uint32_t kRuns = 16, kPairs = 64;
    std::uint32_t far = 0, pairs = 0;
    for (std::uint32_t r = 0; r < kRuns; ++r) {
      const std::uint32_t begin = static_cast<std::uint32_t>(std::uint64_t{count - 1} * r / kRuns);
      const std::uint32_t end = begin + kPairs < count - 1 ? begin + kPairs : count - 1;
      for (std::uint32_t i = begin; i < end; ++i) {
        const std::uint32_t a = indices[3 * i], b = indices[3 * (i + 1)];
        far += (a > b ? a - b : b - a) > 32 ? 1u : 0u;
        ++pairs;
      }
    }
    return 4 * far > pairs;
  }

#if HLBVH_SIMD_SWEEP
  /// The box of vertices p, q, r (lanes 0-2) in SSE registers: the same bits as the scalar path
  /// for finite input (min/max differ from min_f/max_f only in the sign of a zero, which
  /// canonical_zeros makes +0).
  static core::SimdSweep::Box simd_box(__m128 p, __m128 q, __m128 r) {
    return {canonical_zeros(_mm_min_ps(p, _mm_min_ps(q, r))), canonical_zeros(_mm_max_ps(p, _mm_max_ps(q, r)))};
  }
  /// core::canonical_zero lane-wise: a lane whose bits are those of -0 or +0 becomes +0, by
  /// integer operations, exact under flush-to-zero.
  static __m128 canonical_zeros(__m128 v) {
    const __m128i bits = _mm_castps_si128(v);
    const __m128i zero = _mm_cmpeq_epi32(_mm_slli_epi32(bits, 1), _mm_setzero_si128());
    return _mm_castsi128_ps(_mm_andnot_si128(zero, bits));
  }
  /// 0 in lanes 0-2 exactly when every coordinate of p, q, r is finite (p - p is 0 for a finite
  /// coordinate and NaN otherwise); sums of these stay 0 or become NaN.
  static __m128 non_finite_lanes(__m128 p, __m128 q, __m128 r) {
    return _mm_add_ps(_mm_add_ps(_mm_sub_ps(p, p), _mm_sub_ps(q, q)), _mm_sub_ps(r, r));
  }
  /// Whether lanes 0-2 of a non_finite_lanes value (or a sum of them) say "all finite".
  static bool all_finite(__m128 lanes) { return (_mm_movemask_ps(_mm_cmpeq_ps(lanes, _mm_setzero_ps())) & 7) == 7; }
  bool simd_box(std::uint32_t i, core::SimdSweep::Box& out) const {
    const std::uint32_t a = indices ? indices[3 * i] : 3 * i;
    const std::uint32_t b = indices ? indices[3 * i + 1] : 3 * i + 1;
    const std::uint32_t c = indices ? indices[3 * i + 2] : 3 * i + 2;
    const __m128 p = vertex_lanes(a), q = vertex_lanes(b), r = vertex_lanes(c);
    out = simd_box(p, q, r);
    return all_finite(non_finite_lanes(p, q, r));
  }
  /// Vertex v in lanes 0-2 by one 16-byte load (lane 3 is junk); v must not be the last vertex.
  __m128 wide_vertex(std::uint32_t v) const { return _mm_loadu_ps(vertices + 3 * std::size_t{v}); }
  /// Vertex v in lanes 0-2; one 16-byte load unless it is the last vertex.
  __m128 vertex_lanes(std::uint32_t v) const {
    const float* p = vertices + 3 * std::size_t{v};
    if (v + 1 < num_vertices) return _mm_loadu_ps(p);
    return _mm_setr_ps(p[0], p[1], p[2], 0.0f);
  }
#endif
};

/// Boxes given as lo/hi float triples; a box with NaN/Inf or lo > hi is invalid. -0 becomes +0.
struct BoxSource {
  const float* lo;
  const float* hi;
  std::uint32_t count;

  HLBVH_HD bool indices_ok(std::uint32_t) const { return true; }
  HLBVH_HD bool box(std::uint32_t i, core::Aabb& out) const {
    out.lo = core::canonical_zero(core::Vec3{lo[3 * i], lo[3 * i + 1], lo[3 * i + 2]});
    out.hi = core::canonical_zero(core::Vec3{hi[3 * i], hi[3 * i + 1], hi[3 * i + 2]});
    const bool finite = core::is_finite(out.lo.x) && core::is_finite(out.lo.y) && core::is_finite(out.lo.z) &&
                        core::is_finite(out.hi.x) && core::is_finite(out.hi.y) && core::is_finite(out.hi.z);
    return finite && out.lo.x <= out.hi.x && out.lo.y <= out.hi.y && out.lo.z <= out.hi.z;
  }
  template <class Sweep>
  HLBVH_HD bool box_as(std::uint32_t i, core::Aabb& stored, typename Sweep::Box& out) const {
    const bool ok = box(i, stored);
    out = Sweep::load(stored);
    return ok;
  }
};

}  // namespace hlbvh::pipeline
