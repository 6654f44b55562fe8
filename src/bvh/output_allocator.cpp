// The pool behind OutputAllocator: oneTBB's scalable allocator, as for the build's scratch
// buffers (backend/cpu/memory.hpp).
#include "hlbvh/output_allocator.hpp"

#include <string>

#include <tbb/scalable_allocator.h>

#include "hlbvh/errors.hpp"

namespace hlbvh::detail {

namespace {
constexpr std::size_t kAlignment = 64;  // a cache line: nodes never straddle two
}

void* allocate_output(std::size_t bytes) {
  if (bytes == 0) bytes = 1;
  void* p = scalable_aligned_malloc(bytes, kAlignment);
  if (!p) throw OutOfMemory("out of host memory allocating " + std::to_string(bytes) + " bytes of output");
  return p;
}

void free_output(void* p) noexcept { scalable_aligned_free(p); }

}  // namespace hlbvh::detail
