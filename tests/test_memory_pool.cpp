// The library's host memory pool (hlbvh/output_allocator.hpp): the output arrays' allocator,
// the cache of large blocks between builds, and the huge-page advice for them.
#include <gtest/gtest.h>

#include <cstdint>
#include <cstring>
#include <fstream>
#include <sstream>
#include <string>

#include "hlbvh/hlbvh.hpp"
#include "support/scenes.hpp"

namespace hlbvh {
namespace {

// The output arrays skip only the zero-fill of `resize`: values given are still written, and
// memory that cannot be had is an OutOfMemory error, not an abort.
TEST(MemoryPool, OutputArraysKeepGivenValuesAndReportExhaustion) {
  OutputVector<std::uint32_t> v(5, 7u);
  v.resize(8, 9u);
  EXPECT_EQ(v, (OutputVector<std::uint32_t>{7, 7, 7, 7, 7, 9, 9, 9}));
  EXPECT_EQ(reinterpret_cast<std::uintptr_t>(v.data()) % 64, 0u);
  OutputVector<std::uint32_t> copy = v;
  copy.push_back(1);
  EXPECT_EQ(copy.size(), 9u);
  EXPECT_EQ(copy[8], 1u);
  EXPECT_THROW((void)OutputAllocator<Node>().allocate(std::size_t{1} << 56), OutOfMemory);
}

// Freed blocks of 1 MiB and more wait in the pool for a request of about their size (a rebuild
// then takes no fresh, page-faulting memory); release_cached_memory() empties the pool.
TEST(MemoryPool, ReusesLargeBlocksAndReleasesThem) {
  release_cached_memory();
  ASSERT_EQ(detail::cached_bytes(), 0u);
  const std::size_t big = std::size_t{3} << 20;
  void* a = detail::pooled_allocate(big);
  static_cast<char*>(a)[big - 1] = 1;  // writable to its end
  detail::pooled_free(a);
  EXPECT_GE(detail::cached_bytes(), big);
  void* b = detail::pooled_allocate(big - 4096);  // about the same size: the same block
  EXPECT_EQ(b, a);
  EXPECT_EQ(detail::cached_bytes(), 0u);
  detail::pooled_free(b);
  void* c = detail::pooled_allocate(4 * big);  // larger than anything cached: a block of its own
  EXPECT_NE(c, a);
  static_cast<char*>(c)[4 * big - 1] = 1;
  void* d = detail::pooled_allocate(big / 2 - 4096);  // under half the cached block: not given it
  EXPECT_NE(d, a);
  detail::pooled_free(c);
  detail::pooled_free(d);
  // Small blocks are the scalable allocator's alone.
  detail::pooled_free(detail::pooled_allocate(100));
  EXPECT_GE(detail::cached_bytes(), 5 * big);
  release_cached_memory();
  EXPECT_EQ(detail::cached_bytes(), 0u);
  // At most 1 GiB waits: the older of two 600 MiB blocks goes back (neither is touched, so
  // this costs no memory).
  const std::size_t huge = std::size_t{600} << 20;
  void* e = detail::pooled_allocate(huge);
  void* f = detail::pooled_allocate(huge);
  detail::pooled_free(e);
  detail::pooled_free(f);
  EXPECT_GE(detail::cached_bytes(), huge);
  EXPECT_LE(detail::cached_bytes(), std::size_t{1} << 30);
  release_cached_memory();
}

#if defined(__linux__)
/// Whether the kernel has transparent huge pages at all (madvise fails without them).
bool kernel_has_thp() { return std::ifstream("/sys/kernel/mm/transparent_hugepage/enabled").good(); }

/// The VmFlags line of the mapping that holds address p in /proc/self/smaps ("" if none).
std::string vm_flags_of(const void* p) {
  std::ifstream smaps("/proc/self/smaps");
  const auto at = reinterpret_cast<std::uintptr_t>(p);
  std::string line;
  bool inside = false;
  while (std::getline(smaps, line)) {
    std::uintptr_t lo = 0, hi = 0;
    char dash = 0;
    std::istringstream head(line);
    if (head >> std::hex >> lo >> dash >> hi && dash == '-') {
      inside = lo <= at && at < hi;
      continue;
    }
    if (inside && line.rfind("VmFlags:", 0) == 0) return line + " ";
  }
  return "";
}
#endif

// Blocks of 2 MiB and more are 2 MiB aligned and advised for transparent huge pages while that
// is on (the default), plain 64-byte aligned blocks when it is off; the trees are the same.
TEST(MemoryPool, LargeBlocksAreAdvisedForHugePagesUnlessTurnedOff) {
  ASSERT_TRUE(huge_pages_enabled());
  release_cached_memory();  // fresh blocks, not cached ones made under another setting
  const std::size_t big = std::size_t{5} << 20;
  void* p = detail::pooled_allocate(big);
  static_cast<char*>(p)[0] = 1;
  static_cast<char*>(p)[big - 1] = 1;
#if defined(__linux__)
  EXPECT_EQ(reinterpret_cast<std::uintptr_t>(p) % (std::size_t{2} << 20), 0u);
  if (kernel_has_thp()) EXPECT_NE(vm_flags_of(p).find(" hg "), std::string::npos) << vm_flags_of(p);  // MADV_HUGEPAGE
#endif
  void* small = detail::pooled_allocate(std::size_t{1} << 20);  // under 2 MiB: no advice
  EXPECT_EQ(reinterpret_cast<std::uintptr_t>(small) % 64, 0u);
  detail::pooled_free(small);
  detail::pooled_free(p);

  const test::Scene s = test::uniform_scene(100000, 3);  // buffers of several MiB
  const Bvh with = build(s.view());
  set_huge_pages(false);
  EXPECT_FALSE(huge_pages_enabled());
  release_cached_memory();
  void* q = detail::pooled_allocate(big);
#if defined(__linux__)
  EXPECT_EQ(vm_flags_of(q).find(" hg "), std::string::npos) << vm_flags_of(q);
#endif
  detail::pooled_free(q);
  const Bvh without = build(s.view());
  set_huge_pages(true);
  release_cached_memory();
  ASSERT_EQ(with.nodes.size(), without.nodes.size());
  EXPECT_EQ(0, std::memcmp(with.nodes.data(), without.nodes.data(), with.nodes.size() * sizeof(Node)));
  EXPECT_EQ(with.prim_order, without.prim_order);
}

}  // namespace
}  // namespace hlbvh
