// A 3-vector of floats with the few operations the builder needs. Host and device.
#pragma once

#include "core/bits.hpp"
#include "hlbvh/config.hpp"

namespace hlbvh::core {

struct Vec3 {
  float x, y, z;
};

HLBVH_HD inline float get(const Vec3& v, int axis) { return axis == 0 ? v.x : (axis == 1 ? v.y : v.z); }

// Plain comparisons instead of fminf/fmaxf: the same result on every compiler and device. Inputs are
// never NaN here (prepare excludes such primitives), and -0 is canonicalised to +0 before use.
HLBVH_HD inline float min_f(float a, float b) { return b < a ? b : a; }
HLBVH_HD inline float max_f(float a, float b) { return a < b ? b : a; }

HLBVH_HD inline Vec3 min3(const Vec3& a, const Vec3& b) {
  return {min_f(a.x, b.x), min_f(a.y, b.y), min_f(a.z, b.z)};
}
HLBVH_HD inline Vec3 max3(const Vec3& a, const Vec3& b) {
  return {max_f(a.x, b.x), max_f(a.y, b.y), max_f(a.z, b.z)};
}

/// Midpoint computed as a/2 + b/2, which cannot overflow for finite inputs.
HLBVH_HD inline Vec3 midpoint(const Vec3& a, const Vec3& b) {
  return {a.x * 0.5f + b.x * 0.5f, a.y * 0.5f + b.y * 0.5f, a.z * 0.5f + b.z * 0.5f};
}

/// Half of (hi - lo), computed without overflow for finite inputs.
HLBVH_HD inline Vec3 half_extent(const Vec3& lo, const Vec3& hi) {
  return {hi.x * 0.5f - lo.x * 0.5f, hi.y * 0.5f - lo.y * 0.5f, hi.z * 0.5f - lo.z * 0.5f};
}

/// Turns -0 into +0 so that min/max give the same bits whatever the order of their operands.
/// By the bits, not by adding +0: under flush-to-zero (a caller's MXCSR, -ffast-math) the sum
/// would also flush a subnormal coordinate, and a box would no longer hold its primitive.
HLBVH_HD inline float canonical_zero(float v) { return (float_bits(v) << 1) == 0 ? 0.0f : v; }
HLBVH_HD inline Vec3 canonical_zero(const Vec3& v) {
  return {canonical_zero(v.x), canonical_zero(v.y), canonical_zero(v.z)};
}

/// 1 / h for a positive extent h (clamped to stay finite for a subnormal one), 0 for a flat one.
HLBVH_HD inline float inverse_or_zero(float h) {
  if (!(h > 0.0f)) return 0.0f;
  const float inv = 1.0f / h;
  return inv <= 3e38f ? inv : 3e38f;
}

HLBVH_HD inline bool is_finite(float v) {
  // v - v is NaN for NaN and +-Inf, 0 otherwise; the comparison is false for NaN.
  return (v - v) == 0.0f;
}

}  // namespace hlbvh::core
