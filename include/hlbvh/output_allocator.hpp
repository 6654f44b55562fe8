// The allocator of a tree's arrays (Bvh::nodes, Bvh::prim_order).
#pragma once

#include <cstddef>
#include <new>
#include <utility>
#include <vector>

namespace hlbvh {

namespace detail {
/// `bytes` from the library's pool (oneTBB's scalable allocator), 64-byte aligned (2 MiB
/// aligned from 2 MiB on while huge pages are enabled); throws hlbvh::OutOfMemory. The build's
/// scratch buffers come from here too.
void* pooled_allocate(std::size_t bytes);
void pooled_free(void* p) noexcept;
/// Bytes of freed blocks the pool keeps for reuse (its cache of blocks of 1 MiB and more, at
/// most 1 GiB).
std::size_t cached_bytes();
}  // namespace detail

/// Returns the host memory that the library's pool keeps between builds (the freed scratch
/// and output blocks of earlier builds: up to 32 blocks of 1 MiB or more and 1 GiB in all, and
/// what oneTBB's scalable allocator keeps below that) to the system. Memory of live trees is not affected;
/// the next build maps what it needs afresh.
void release_cached_memory();

/// Whether the pool's new blocks of 2 MiB or more are advised to the kernel for transparent
/// huge pages (Linux `madvise(MADV_HUGEPAGE)`; elsewhere a no-op): on by default. Fewer TLB
/// misses in the build's random reads of its big arrays, and in traversals of a big tree; where
/// the system's THP setting is `never` nothing changes. With the kernel's `defrag` setting at
/// `madvise` (a common default) a page fault in such a block may wait for the kernel to compact
/// memory, which is what turning this off avoids. Blocks already made keep their advice.
void set_huge_pages(bool enabled);
[[nodiscard]] bool huge_pages_enabled();

/// A standard allocator with two differences from std::allocator, both for the build's sake:
/// - memory comes from oneTBB's scalable allocator, which keeps freed blocks for reuse, so a
///   rebuild (a renderer's per-frame build) does not pay the kernel's page faults and zero-fill
///   for a fresh mapping of its output;
/// - `resize` default-initialises: a build writes every node and slot it allocates, so the
///   value-initialising pass of std::allocator (a serial memset of the whole output) is skipped.
///   Elements added by `resize` hold indeterminate values until written, as with `new T[n]`.
/// Everything else (copy, assign, insert, push_back with a value) behaves as with std::vector.
template <class T>
class OutputAllocator {
 public:
  using value_type = T;

  OutputAllocator() noexcept = default;
  template <class U>
  OutputAllocator(const OutputAllocator<U>&) noexcept {}

  T* allocate(std::size_t n) {
    if (n > static_cast<std::size_t>(-1) / sizeof(T)) throw std::bad_array_new_length();
    return static_cast<T*>(detail::pooled_allocate(n * sizeof(T)));
  }
  void deallocate(T* p, std::size_t) noexcept { detail::pooled_free(p); }

  /// Default-initialisation for `resize(n)` and `vector(n)`; any other construction as usual.
  template <class U>
  void construct(U* p) noexcept(noexcept(::new (static_cast<void*>(p)) U)) {
    ::new (static_cast<void*>(p)) U;
  }
  template <class U, class... Args>
  void construct(U* p, Args&&... args) {
    ::new (static_cast<void*>(p)) U(std::forward<Args>(args)...);
  }

  friend bool operator==(const OutputAllocator&, const OutputAllocator&) noexcept { return true; }
};

/// The array type of a tree's nodes and primitive order.
template <class T>
using OutputVector = std::vector<T, OutputAllocator<T>>;

}  // namespace hlbvh
