// The pool behind OutputAllocator and the CPU build's scratch buffers (backend/cpu/memory.hpp):
// oneTBB's scalable allocator, which keeps freed large blocks for the next build.
#include "hlbvh/output_allocator.hpp"

#include <string>

#include <tbb/scalable_allocator.h>

#include "hlbvh/errors.hpp"

namespace hlbvh::detail {

namespace {
constexpr std::size_t kAlignment = 64;  // a cache line: nodes never straddle two
}

void* pooled_allocate(std::size_t bytes) {
  if (bytes == 0) bytes = 1;
  void* p = scalable_aligned_malloc(bytes, kAlignment);
  if (!p) throw OutOfMemory("out of host memory allocating " + std::to_string(bytes) + " bytes");
  return p;
}

void pooled_free(void* p) noexcept { scalable_aligned_free(p); }

}  // namespace hlbvh::detail
