// The ray/box slab test of the traversals, conservative: it never rejects a box that holds a
// hit the triangle test (ray_triangle.hpp) would report.
//
// Two sources of error are covered. The slab distances themselves round: T. Ize, "Robust BVH
// Ray Traversal", JCGT 2(2), 2013, shows that growing the far distance by 1 + 2 gamma(3) covers
// that. And the triangle test works on rounded sheared coordinates, so its hit point may lie a
// few ulps of |vertex - origin| outside the triangle's box, and its t a few ulps of the same
// off: the box is padded by 64 ulps of M, the largest |corner - origin| of the root box (which
// bounds every vertex), converted per axis into t with |1/dir|.
//
// dir components of zero (or whose inverse overflows) make 1/dir infinite: (plane - origin) * inf
// is +-inf, or NaN when the origin lies on the plane. The near/far planes are picked by the sign
// of 1/dir once per ray (not by min/max per box), and the running max/min skip NaN, so a NaN
// leaves that slab open: conservative. A zero axis gets no padding: its sheared coordinate is an
// exactly rounded difference whose sign is exact, so a vertex beyond the slab is beyond it for
// the triangle test too.
#pragma once

#include <cfloat>

#include "hlbvh/config.hpp"
#include "hlbvh/node.hpp"
#include "query/ray_triangle.hpp"

namespace hlbvh::query {

/// 1 + 2 gamma(3) with gamma(n) = n u / (1 - n u), u = 2^-24 (Ize 2013), and its shrinking twin
/// for negative far distances.
inline constexpr float kFarGrow = 1.0f + 2.0f * (3.0f * 0x1p-24f) / (1.0f - 3.0f * 0x1p-24f);
inline constexpr float kFarShrink = 1.0f - 2.0f * (3.0f * 0x1p-24f) / (1.0f - 3.0f * 0x1p-24f);
/// The padding in units of M (64 ulps at 1.0).
inline constexpr float kPadScale = 64.0f * 0x1p-24f;

/// The per-ray part of the slab test.
struct BoxRay {
  float org[3];
  float inv[3];
  float pad[3];  // in t, per axis
  bool neg[3];   // the sign bit of inv: the near plane is hi
};

HLBVH_HD inline float max_skip_nan(float acc, float x) { return x > acc ? x : acc; }
HLBVH_HD inline float min_skip_nan(float acc, float x) { return x < acc ? x : acc; }

/// `dir` finite and non-zero; `root` is the box of the whole tree.
HLBVH_HD inline BoxRay make_box_ray(const float org[3], const float dir[3], const Node& root) {
  BoxRay r;
  float m = 0.0f;
  for (int k = 0; k < 3; ++k) {
    m = max_skip_nan(m, abs_f(root.lo[k] - org[k]));
    m = max_skip_nan(m, abs_f(root.hi[k] - org[k]));
  }
  const float pad = m * kPadScale;
  for (int k = 0; k < 3; ++k) {
    r.org[k] = org[k];
    r.inv[k] = 1.0f / dir[k];  // +-inf for +-0: keeps the sign of a signed zero
    r.neg[k] = r.inv[k] < 0.0f;
    r.pad[k] = dir[k] == 0.0f ? 0.0f : pad * abs_f(r.inv[k]);
  }
  return r;
}

/// True when the ray, clipped to [t_lo, t_hi], may meet the box; `t_enter` is then a lower bound
/// of every t a hit inside can report (for order and pruning).
HLBVH_HD inline bool enter_box(const BoxRay& r, const float* lo, const float* hi, float t_lo, float t_hi,
                               float& t_enter) {
  float tn = t_lo, tf = t_hi;
  for (int k = 0; k < 3; ++k) {
    const float a = (lo[k] - r.org[k]) * r.inv[k];
    const float b = (hi[k] - r.org[k]) * r.inv[k];
    const float near_k = (r.neg[k] ? b : a) - r.pad[k];
    float far_k = r.neg[k] ? a : b;
    far_k = far_k * (far_k < 0.0f ? kFarShrink : kFarGrow) + r.pad[k];
    tn = max_skip_nan(tn, near_k);
    tf = min_skip_nan(tf, far_k);
  }
  t_enter = tn;
  return tn <= tf;
}

HLBVH_HD inline bool enter_box(const BoxRay& r, const Node& n, float t_lo, float t_hi, float& t_enter) {
  return enter_box(r, n.lo, n.hi, t_lo, t_hi, t_enter);
}

}  // namespace hlbvh::query
