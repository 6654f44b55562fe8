// Integer atomics with one spelling on host and device. Only order-independent operations
// (add of integers, min, max) are offered, so their results never depend on thread timing.
#pragma once

#include <cstdint>

#include "hlbvh/config.hpp"

#if !HLBVH_DEVICE_CODE
#include <atomic>
#endif

namespace hlbvh::core {

HLBVH_HD inline std::uint32_t atomic_add(std::uint32_t* p, std::uint32_t v) {
#if HLBVH_DEVICE_CODE
  return atomicAdd(p, v);
#else
  return std::atomic_ref<std::uint32_t>(*p).fetch_add(v, std::memory_order_relaxed);
#endif
}

HLBVH_HD inline void atomic_min(std::uint32_t* p, std::uint32_t v) {
#if HLBVH_DEVICE_CODE
  atomicMin(p, v);
#else
  std::atomic_ref<std::uint32_t> a(*p);
  std::uint32_t cur = a.load(std::memory_order_relaxed);
  while (v < cur && !a.compare_exchange_weak(cur, v, std::memory_order_relaxed)) {
  }
#endif
}

HLBVH_HD inline void atomic_max(std::uint32_t* p, std::uint32_t v) {
#if HLBVH_DEVICE_CODE
  atomicMax(p, v);
#else
  std::atomic_ref<std::uint32_t> a(*p);
  std::uint32_t cur = a.load(std::memory_order_relaxed);
  while (v > cur && !a.compare_exchange_weak(cur, v, std::memory_order_relaxed)) {
  }
#endif
}

}  // namespace hlbvh::core
