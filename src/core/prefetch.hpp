// A software prefetch that the optimiser keeps.
//
// GCC models __builtin_prefetch (and _mm_prefetch, built on it) as free of side effects, so a
// function or lambda that only reads and prefetches counts as pure, and a call to it whose
// result is unused is deleted before it could be inlined: finalize's look-ahead over the block
// sources (change 47) was compiled away that way, and so was a first form of
// prefetch_task_inputs (bottom_block.hpp). An asm statement is a side effect the optimiser
// must keep, wherever the helper is called from.
#pragma once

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

}  // namespace hlbvh::core
