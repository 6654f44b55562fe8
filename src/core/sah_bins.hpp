// Binned SAH (Wald 2007): primitives or clusters fall into bins by centroid along each axis, and
// the cost is evaluated at every bin boundary.
#pragma once

#include <cstdint>

#include "core/aabb.hpp"
#include "core/sweep_box.hpp"

#if defined(__SSE2__) && !defined(__CUDA_ARCH__)
#include <emmintrin.h>
#define HLBVH_SIMD_BINS 1
#endif

namespace hlbvh::core {

inline constexpr int kMaxBins = 64;

// A bin holds what the SAH needs and no more (the children's centroid bounds are gathered when the
// items are partitioned, once, instead of in every bin of every axis).
struct Bin {
  Aabb box;             // union of the boxes binned here
  std::uint32_t count;  // weight: primitives of the binned items
};

HLBVH_HD inline Bin empty_bin() { return {empty_box(), 0u}; }

HLBVH_HD inline void bin_add(Bin& b, const Aabb& box, std::uint32_t weight) {
  b.box = merge(b.box, box);
  b.count += weight;
}

/// A bin whose box is in a sweep's form (core/sweep_box.hpp: on the host one min and one max per
/// update); the same values as bin_add, since min and max are exact in any order.
template <class Sweep>
struct SweepBin {
  typename Sweep::Box box;
  std::uint32_t count;

  HLBVH_HD static SweepBin empty() { return {Sweep::empty(), 0u}; }
  HLBVH_HD void add(const typename Sweep::Box& b, std::uint32_t weight) {
    box = Sweep::merge(box, b);
    count += weight;
  }
  HLBVH_HD Bin bin() const { return {Sweep::aabb(box), count}; }
};


/// Maps centroids to bins along the three axes of a task's centroid bounds.
struct BinFrame {
  Vec3 half_lo;
  Vec3 inv_half;  // 0 on an axis where all centroids are equal
  int bins;
};

HLBVH_HD inline BinFrame make_bin_frame(const Aabb& cbounds, int bins) {
  const Vec3 h = half_extent(cbounds.lo, cbounds.hi);
  return {{cbounds.lo.x * 0.5f, cbounds.lo.y * 0.5f, cbounds.lo.z * 0.5f},
          {inverse_or_zero(h.x), inverse_or_zero(h.y), inverse_or_zero(h.z)},
          bins};
}

HLBVH_HD inline int bin_index(const BinFrame& f, const Vec3& c, int axis) {
  const float t = (get(c, axis) * 0.5f - get(f.half_lo, axis)) * get(f.inv_half, axis);
  const float q = t * static_cast<float>(f.bins);
  if (!(q > 0.0f)) return 0;
  if (q >= static_cast<float>(f.bins - 1)) return f.bins - 1;
  return static_cast<int>(q);
}

/// bin_index along the three axes at once. On the host (SSE2) the three are computed lane-wise:
/// the same IEEE operations, and max(q, 0) then min(q, bins - 1) before truncation clamp
/// exactly as bin_index's two tests do (NaN to bin 0).
#if HLBVH_SIMD_BINS
/// bin_index of a centroid in lanes 0-2 along the three axes (lane 3: 0).
inline __m128i bin_cells_simd(const BinFrame& f, __m128 c) {
  const __m128 t = _mm_mul_ps(_mm_sub_ps(_mm_mul_ps(c, _mm_set1_ps(0.5f)),
                                         _mm_setr_ps(f.half_lo.x, f.half_lo.y, f.half_lo.z, 0.0f)),
                              _mm_setr_ps(f.inv_half.x, f.inv_half.y, f.inv_half.z, 0.0f));
  const __m128 q = _mm_mul_ps(t, _mm_set1_ps(static_cast<float>(f.bins)));
  const __m128 clamped = _mm_min_ps(_mm_max_ps(q, _mm_setzero_ps()), _mm_set1_ps(static_cast<float>(f.bins - 1)));
  return _mm_cvttps_epi32(clamped);
}
/// bin_indices of a centroid in lanes 0-2 (lane 3 is ignored).
inline void bin_indices_simd(const BinFrame& f, __m128 c, int out[3]) {
  const __m128i i = bin_cells_simd(f, c);
  out[0] = _mm_cvtsi128_si32(i);
  out[1] = _mm_cvtsi128_si32(_mm_shuffle_epi32(i, _MM_SHUFFLE(1, 1, 1, 1)));
  out[2] = _mm_cvtsi128_si32(_mm_shuffle_epi32(i, _MM_SHUFFLE(2, 2, 2, 2)));
}
#endif

HLBVH_HD inline void bin_indices(const BinFrame& f, const Vec3& c, int out[3]) {
#if HLBVH_SIMD_BINS
  bin_indices_simd(f, _mm_setr_ps(c.x, c.y, c.z, 0.0f), out);
#else
  for (int a = 0; a < 3; ++a) out[a] = bin_index(f, c, a);
#endif
}

/// The side of a boundary (bins [0, bin] go left) for a centroid, without its bin: bin_index is
/// monotone in q (NaN and q <= 0 give bin 0, q >= bins - 1 the last), so bin_index <= bin is
/// exactly q < bin + 1 for every q, NaN included, given bin <= bins - 2 (every valid boundary).
/// One multiply-add chain and a compare: the partition's test of every item.
struct BinCut {
  int axis;
  float half_lo, inv_half, bins, limit;

  HLBVH_HD bool left(const Vec3& c) const { return left_on(get(c, axis)); }
  /// left() given the centroid's coordinate on `axis`.
  HLBVH_HD bool left_on(float coordinate) const {
    const float t = (coordinate * 0.5f - half_lo) * inv_half;  // bin_index's operations
    return !(t * bins >= limit);
  }
};

HLBVH_HD inline BinCut make_bin_cut(const BinFrame& f, int axis, int bin) {
  return {axis, get(f.half_lo, axis), get(f.inv_half, axis), static_cast<float>(f.bins), static_cast<float>(bin + 1)};
}

/// bin_indices of the centroid of a box in a sweep's form (core::centroid's values: lo / 2 +
/// hi / 2), for loops that hold the box already.
HLBVH_HD inline void bin_indices_of_box(const BinFrame& f, const ScalarSweep::Box& b, int out[3]) {
  bin_indices(f, centroid(b), out);
}
#if HLBVH_SIMD_BINS
inline void bin_indices_of_box(const BinFrame& f, const SimdSweep::Box& b, int out[3]) {
  bin_indices_simd(f, SimdSweep::centroid_point(b).lo, out);
}
#endif

/// Adds an item, binned by the centroid of its box (core::centroid's values), with its box and
/// weight to its bin on each of the three axes; `bins` holds the axes' bins one after another,
/// `nb` each.
template <class Sweep>
HLBVH_HD inline void bin_box(SweepBin<Sweep>* bins, int nb, const BinFrame& f, const typename Sweep::Box& box,
                             std::uint32_t weight) {
  int bin[3];
  bin_indices_of_box(f, box, bin);
  for (int a = 0; a < 3; ++a) bins[a * nb + bin[a]].add(box, weight);
}

/// The best boundary: left child = bins [0, bin], right child = bins (bin, bins).
struct BinSplit {
  int axis;
  int bin;
  float cost;  // count_l * area_l + count_r * area_r
  bool valid;  // false when no boundary leaves both sides non-empty
};

/// `bin(axis, i)` gives bin i of an axis (3 * nbins bins). Ties go to the lower axis, then the
/// lower bin, so the choice is the same on every backend. Taking an accessor lets a caller read
/// bins where they lie (on the GPU: no copy of them in per-thread memory).
template <class BinAt>
HLBVH_HD inline BinSplit best_bin_split_at(BinAt bin, int nbins, AreaScale s) {
  BinSplit best{0, 0, 0.0f, false};
  float right_area[kMaxBins];
  std::uint32_t right_count[kMaxBins];
  for (int axis = 0; axis < 3; ++axis) {
    Aabb acc = empty_box();
    std::uint32_t cnt = 0;
    for (int i = nbins - 1; i > 0; --i) {
      const Bin b = bin(axis, i);
      acc = merge(acc, b.box);
      cnt += b.count;
      right_area[i] = half_area(acc, s);
      right_count[i] = cnt;
    }
    acc = empty_box();
    cnt = 0;
    for (int i = 0; i < nbins - 1; ++i) {
      const Bin b = bin(axis, i);
      acc = merge(acc, b.box);
      cnt += b.count;
      if (cnt == 0 || right_count[i + 1] == 0) continue;
      const float cost = static_cast<float>(cnt) * half_area(acc, s) +
                         static_cast<float>(right_count[i + 1]) * right_area[i + 1];
      if (!best.valid || cost < best.cost) best = {axis, i, cost, true};
    }
  }
  return best;
}

/// The same over an array of 3 * nbins bins, axis-major.
struct BinArray {
  const Bin* bins;
  int nbins;
  HLBVH_HD Bin operator()(int axis, int i) const { return bins[axis * nbins + i]; }
};
HLBVH_HD inline BinSplit best_bin_split(const Bin* bins, int nbins, AreaScale s) {
  return best_bin_split_at(BinArray{bins, nbins}, nbins, s);
}

}  // namespace hlbvh::core
