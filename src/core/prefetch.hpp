// A software prefetch that the optimiser keeps.
//
// GCC models __builtin_prefetch (and _mm_prefetch, built on it) as free of side effects, so a
// function or lambda that only reads and prefetches counts as pure, and a call to it whose
// result is unused is deleted before it could be inlined: finalize's look-ahead over the block
// sources (change 47) was compiled away that way, and so was a first form of the bottom
// tasks' look-ahead (prefetch_bottom_task, bottom_block.hpp). An asm statement is a side
// effect the optimiser must keep, wherever the helper is called from.
#pragma once

#include <cstddef>

#include "hlbvh/config.hpp"

namespace hlbvh::core {

/// Fetches the cache line holding `p` into every level of the cache; does nothing on a device.
/// `p` need not point into an object: a prefetch never faults.
HLBVH_HD inline void prefetch(const void* p) {
#if defined(__CUDA_ARCH__)
  (void)p;
#elif defined(__x86_64__) || defined(__i386__)
  asm volatile("prefetcht0 %0" : : "m"(*static_cast<const char*>(p)));
#else
  __builtin_prefetch(p);
  asm volatile("" : : "r"(p));
#endif
}

/// Fetches up to `lines` cache lines of the `bytes` bytes at `lo`, from the last one down (the
/// order a right-to-left builder reads or writes them in).
HLBVH_HD inline void prefetch_tail(const void* lo, std::size_t bytes, int lines) {
  const char* p = static_cast<const char*>(lo);
  for (int k = 0; k < lines && std::size_t{64} * static_cast<std::size_t>(k) < bytes; ++k)
    prefetch(p + (bytes - 1 - std::size_t{64} * static_cast<std::size_t>(k)));
}

}  // namespace hlbvh::core
