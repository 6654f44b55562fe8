// The pool behind OutputAllocator and the CPU build's scratch buffers (backend/cpu/memory.hpp):
// oneTBB's scalable allocator, which keeps freed large blocks for the next build, and in front
// of it a cache of the library's own for its biggest blocks.
#include "hlbvh/output_allocator.hpp"

#include <atomic>
#include <cstdint>
#include <mutex>
#include <string>
#include <vector>

#include <tbb/scalable_allocator.h>

#if defined(__linux__)
#include <sys/mman.h>
#endif

#include "hlbvh/errors.hpp"

namespace hlbvh::detail {

namespace {
constexpr std::size_t kAlignment = 64;  // a cache line: nodes never straddle two

/// Blocks from this size on are kept here when freed, for a later request of about their size.
/// The scalable allocator keeps large blocks only within a size and age budget of its own and
/// maps the others afresh, so each build of a large mesh paid the kernel's page faults and
/// zero-fill for its biggest buffers again (fg_hawaii, 2M triangles: 150 MB a build, half of
/// its build time; docs/PERFORMANCE.md, change 75). Its own "huge block" mode would keep them
/// too, but for every user of the allocator in the process, not just this library's blocks.
constexpr std::size_t kCachedBlock = std::size_t{1} << 20;
/// At most this many blocks, and this many bytes, wait in the cache (a build holds about a
/// dozen large buffers at once; a 2M-triangle build about 600 MB); beyond either the oldest go
/// back to the allocator, and a block larger than the byte budget is not kept at all.
constexpr std::size_t kCachedBlocks = 32;
constexpr std::size_t kCachedBytes = std::size_t{1} << 30;

/// Blocks from this size on are aligned to it and, where the system has transparent huge
/// pages, advised to be backed by them (huge_pages_enabled). A build reads its big arrays at
/// random (the box gather of the sort, the block copies of finalize) and its working set is
/// several times what the TLB of 4 KiB pages covers: with 2 MiB pages the robot build (188K
/// triangles, 2 threads) measured 3% faster, finalize 10% (docs/PERFORMANCE.md, change 97).
constexpr std::size_t kHugePage = std::size_t{2} << 20;
std::atomic<bool> huge_pages_on{true};

void* allocate_block(std::size_t bytes) {
#if defined(__linux__) && defined(MADV_HUGEPAGE)
  if (bytes >= kHugePage && huge_pages_on.load(std::memory_order_relaxed)) {
    void* p = scalable_aligned_malloc(bytes, kHugePage);
    // Advice only: where the kernel has no huge pages (or none to spare) the block keeps small
    // ones. The tail past the last whole huge page stays as it is.
    if (p) madvise(p, bytes & ~(kHugePage - 1), MADV_HUGEPAGE);
    return p;
  }
#endif
  return scalable_aligned_malloc(bytes, kAlignment);
}

struct BlockCache {
  struct Block {
    void* p;
    std::size_t bytes;  // usable size
  };
  std::mutex mutex;
  std::vector<Block> blocks;  // oldest first
  std::size_t bytes_held = 0;

  /// A cached block of at least `bytes` and at most twice that (the smallest such), or null.
  void* take(std::size_t bytes) {
    const std::lock_guard<std::mutex> lock(mutex);
    std::size_t best = blocks.size();
    for (std::size_t i = 0; i < blocks.size(); ++i)
      if (blocks[i].bytes >= bytes && blocks[i].bytes / 2 <= bytes &&
          (best == blocks.size() || blocks[i].bytes < blocks[best].bytes))
        best = i;
    if (best == blocks.size()) return nullptr;
    void* p = blocks[best].p;
    bytes_held -= blocks[best].bytes;
    blocks.erase(blocks.begin() + static_cast<std::ptrdiff_t>(best));
    return p;
  }
  /// Keeps block p (`bytes` usable, at most kCachedBytes), evicting the oldest as needed.
  void put(void* p, std::size_t bytes) {
    std::vector<Block> evicted;
    {
      const std::lock_guard<std::mutex> lock(mutex);
      while (!blocks.empty() && (blocks.size() == kCachedBlocks || bytes_held + bytes > kCachedBytes)) {
        evicted.push_back(blocks.front());
        bytes_held -= blocks.front().bytes;
        blocks.erase(blocks.begin());
      }
      blocks.push_back({p, bytes});
      bytes_held += bytes;
    }
    for (const Block& b : evicted) scalable_aligned_free(b.p);
  }
  void clear() {
    std::vector<Block> all;
    {
      const std::lock_guard<std::mutex> lock(mutex);
      all.swap(blocks);
      bytes_held = 0;
    }
    for (const Block& b : all) scalable_aligned_free(b.p);
  }
};

BlockCache& block_cache() {
  static BlockCache* cache = new BlockCache;  // never destroyed: frees may come from static destructors
  return *cache;
}
}  // namespace

void* pooled_allocate(std::size_t bytes) {
  if (bytes == 0) bytes = 1;
  if (bytes >= kCachedBlock)
    if (void* p = block_cache().take(bytes)) return p;
  void* p = allocate_block(bytes);
  if (!p) {  // what the cache holds may be what is missing
    block_cache().clear();
    p = allocate_block(bytes);
  }
  if (!p) throw OutOfMemory("out of host memory allocating " + std::to_string(bytes) + " bytes");
  return p;
}

void pooled_free(void* p) noexcept {
  if (!p) return;
  const std::size_t bytes = scalable_msize(p);
  if (bytes >= kCachedBlock && bytes <= kCachedBytes) {
    try {
      block_cache().put(p, bytes);
      return;
    } catch (...) {  // no room to remember it: back to the allocator
    }
  }
  scalable_aligned_free(p);
}

std::size_t cached_bytes() {
  BlockCache& c = block_cache();
  const std::lock_guard<std::mutex> lock(c.mutex);
  return c.bytes_held;
}

}  // namespace hlbvh::detail

namespace hlbvh {

void set_huge_pages(bool enabled) { detail::huge_pages_on.store(enabled, std::memory_order_relaxed); }

bool huge_pages_enabled() { return detail::huge_pages_on.load(std::memory_order_relaxed); }

void release_cached_memory() {
  detail::block_cache().clear();
  scalable_allocation_command(TBBMALLOC_CLEAN_ALL_BUFFERS, nullptr);
}

}  // namespace hlbvh
