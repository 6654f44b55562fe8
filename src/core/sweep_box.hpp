// Box arithmetic for the one-thread hot loops (the full SAH sweep of small top tasks, the bins
// of depth-first top tasks, the boxes of bottom blocks), in two forms with the same results bit
// for bit: plain floats (any device), and SSE on the host, where a merge is two instructions
// instead of six and the half area five lane-wise operations instead of eleven.
// Both do the same IEEE operations in the same order (min/max, then hi/2 - lo/2, the scale, and
// (xy + yz) + zx), so the chosen splits do not depend on which one ran.
#pragma once

#include <cfloat>
#include <cstdint>
#include <cstring>

#include "core/aabb.hpp"
#include "hlbvh/node.hpp"

#if defined(__SSE__) && !defined(__CUDA_ARCH__)
#include <emmintrin.h>  // _mm_loadl_epi64, _mm_castsi128_ps
#include <xmmintrin.h>
#define HLBVH_SIMD_SWEEP 1
#endif

namespace hlbvh::core {

/// The portable form: core::Aabb as it is.
struct ScalarSweep {
  using Box = Aabb;
  HLBVH_HD static Box load(const Aabb& b) { return b; }
  HLBVH_HD static Box empty() { return empty_box(); }
  HLBVH_HD static Box merge(const Box& a, const Box& b) { return core::merge(a, b); }
  /// Half area of a box that is not empty (the sweeps merge at least one box first).
  HLBVH_HD static float area(const Box& a, AreaScale s) { return half_area(a, s); }
  HLBVH_HD static Aabb aabb(const Box& a) { return a; }
  HLBVH_HD static void store(Aabb* dst, const Box& b) { *dst = b; }
  /// A point as a box (lo = hi = p).
  HLBVH_HD static Box point(const Vec3& p) { return {p, p}; }
  /// The box's centroid as a point box (core::centroid: lo / 2 + hi / 2).
  HLBVH_HD static Box centroid_point(const Box& b) {
    const Vec3 c = centroid(b);
    return {c, c};
  }
  /// Writes an output node with this box.
  HLBVH_HD static void store_node(Node* dst, const Box& b, std::uint32_t a, std::uint32_t w) {
    *dst = Node{{b.lo.x, b.lo.y, b.lo.z}, {b.hi.x, b.hi.y, b.hi.z}, a, w};
  }
};

#if HLBVH_SIMD_SWEEP
/// The host form: lo and hi in the first three lanes of an SSE register each (lane 3 holds
/// another finite coordinate of the box and is never read).
struct SimdSweep {
  struct Box {
    __m128 lo, hi;
  };
  static Box load(const Aabb& b) {
    static_assert(sizeof(Aabb) == 24, "lo.x .. hi.z are six consecutive floats");
    const float* f = &b.lo.x;  // two overlapping 16-byte loads inside the box: lo.xyz hi.x, lo.z hi.xyz
    const __m128 hi = _mm_loadu_ps(f + 2);
    return {_mm_loadu_ps(f), _mm_shuffle_ps(hi, hi, _MM_SHUFFLE(0, 3, 2, 1))};
  }
  static Box empty() { return {_mm_set1_ps(FLT_MAX), _mm_set1_ps(-FLT_MAX)}; }
  // minps/maxps return the second operand on ties, as min_f/max_f do; inputs are never NaN.
  static Box merge(const Box& a, const Box& b) { return {_mm_min_ps(b.lo, a.lo), _mm_max_ps(b.hi, a.hi)}; }
  static float area(const Box& a, AreaScale s) {
    const __m128 half = _mm_set1_ps(0.5f);
    __m128 h = _mm_sub_ps(_mm_mul_ps(a.hi, half), _mm_mul_ps(a.lo, half));
    h = _mm_mul_ps(h, _mm_set1_ps(s.inv_scale));
    const __m128 p = _mm_mul_ps(h, _mm_shuffle_ps(h, h, _MM_SHUFFLE(3, 0, 2, 1)));  // xy, yz, zx
    const __m128 xy_yz = _mm_add_ss(p, _mm_shuffle_ps(p, p, _MM_SHUFFLE(1, 1, 1, 1)));
    return _mm_cvtss_f32(_mm_add_ss(xy_yz, _mm_shuffle_ps(p, p, _MM_SHUFFLE(2, 2, 2, 2))));
  }
  static Aabb aabb(const Box& a) {
    alignas(16) float lo[4], hi[4];
    _mm_store_ps(lo, a.lo);
    _mm_store_ps(hi, a.hi);
    return {{lo[0], lo[1], lo[2]}, {hi[0], hi[1], hi[2]}};
  }
  /// Two overlapping stores fill the six floats: lo.xyz (and hi.x, overwritten), lo.z hi.xyz.
  static void store(Aabb* dst, const Box& b) {
    float* f = &dst->lo.x;
    _mm_storeu_ps(f, b.lo);
    const __m128 z_hi = _mm_shuffle_ps(b.hi, b.hi, _MM_SHUFFLE(2, 1, 0, 0));
    _mm_storeu_ps(f + 2, _mm_move_ss(z_hi, _mm_shuffle_ps(b.lo, b.lo, _MM_SHUFFLE(2, 2, 2, 2))));
  }
  /// A point as a box: x, y, z and a zero in lane 3 (12 bytes read, not 16: the point may end
  /// its array).
  static Box point(const Vec3& p) {
    static_assert(sizeof(Vec3) == 12, "x, y, z are three consecutive floats");
    // x and y by one 8-byte load that needs no alignment (_mm_load_sd reads through a double*,
    // which a float's address need not align).
    const __m128 xy = _mm_castsi128_ps(_mm_loadl_epi64(reinterpret_cast<const __m128i*>(&p.x)));
    const __m128 v = _mm_movelh_ps(xy, _mm_load_ss(&p.z));
    return {v, v};
  }
  static Box centroid_point(const Box& b) {
    const __m128 half = _mm_set1_ps(0.5f);
    const __m128 c = _mm_add_ps(_mm_mul_ps(b.lo, half), _mm_mul_ps(b.hi, half));
    return {c, c};
  }
  /// Three overlapping stores inside the node: lo (lane 3 lands on hi[0]), hi (lane 3 lands on
  /// a), then a and b.
  static void store_node(Node* dst, const Box& b, std::uint32_t a, std::uint32_t w) {
    static_assert(sizeof(Node) == 32, "lo, hi, a, b are eight consecutive words");
    _mm_storeu_ps(dst->lo, b.lo);
    _mm_storeu_ps(dst->hi, b.hi);
    const std::uint64_t ab = std::uint64_t{a} | std::uint64_t{w} << 32;  // little-endian: a first
    std::memcpy(&dst->a, &ab, sizeof ab);
  }
};
using DefaultSweep = SimdSweep;
#else
using DefaultSweep = ScalarSweep;
#endif

/// The bounds of the points a partition sends to each of its two sides, in `Sweep`'s box form
/// (registers on the host; min/max, so the values core::merge gives). A branch, not an index
/// by side: an indexed pair would live in memory.
template <class Sweep>
struct SideBounds {
  typename Sweep::Box left = Sweep::empty(), right = Sweep::empty();
  HLBVH_HD void add(bool to_left, const Vec3& p) {
    const typename Sweep::Box b = Sweep::point(p);
    if (to_left)
      left = Sweep::merge(left, b);
    else
      right = Sweep::merge(right, b);
  }
  HLBVH_HD Aabb aabb(int side) const { return Sweep::aabb(side == 0 ? left : right); }
};

}  // namespace hlbvh::core
