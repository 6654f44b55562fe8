// Bit tricks shared by host and device.
#pragma once

#include <cstdint>

#include "hlbvh/config.hpp"

namespace hlbvh::core {

/// Index of the highest set bit; x must be non-zero.
HLBVH_HD inline int highest_bit(std::uint32_t x) {
#if HLBVH_DEVICE_CODE
  return 31 - __clz(x);
#else
  return 31 - __builtin_clz(x);
#endif
}
HLBVH_HD inline int highest_bit(std::uint64_t x) {
#if HLBVH_DEVICE_CODE
  return 63 - __clzll(static_cast<long long>(x));
#else
  return 63 - __builtin_clzll(x);
#endif
}

/// Sorts a[0, m) ascending by insertion. For unique items (callers put a position in the low
/// bits) the order is the one any sort gives, so it is stable in effect. Few items: in cache.
HLBVH_HD inline void insertion_sort(std::uint64_t* a, std::uint32_t m) {
  for (std::uint32_t i = 1; i < m; ++i) {
    const std::uint64_t x = a[i];
    std::uint32_t j = i;
    for (; j > 0 && a[j - 1] > x; --j) a[j] = a[j - 1];
    a[j] = x;
  }
}

/// The bit pattern of a float.
HLBVH_HD inline std::uint32_t float_bits(float f) {
#if HLBVH_DEVICE_CODE
  return __float_as_uint(f);
#else
  std::uint32_t u;
  __builtin_memcpy(&u, &f, 4);
  return u;
#endif
}

/// Order-preserving map of floats to unsigned integers: a < b exactly when key(a) < key(b)
/// (for non-NaN floats with -0 canonicalised). Lets box bounds be merged with integer atomics.
HLBVH_HD inline std::uint32_t float_to_key(float f) {
  const std::uint32_t u = float_bits(f);
  return (u & 0x80000000u) ? ~u : (u | 0x80000000u);
}
HLBVH_HD inline float key_to_float(std::uint32_t k) {
  const std::uint32_t u = (k & 0x80000000u) ? (k & 0x7fffffffu) : ~k;
#if HLBVH_DEVICE_CODE
  return __uint_as_float(u);
#else
  float f;
  __builtin_memcpy(&f, &u, 4);
  return f;
#endif
}

}  // namespace hlbvh::core
