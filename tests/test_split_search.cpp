// The bottom level's spatial-median split search against the plain definitions.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdint>
#include <random>
#include <vector>

#include "core/bits.hpp"
#include "core/split_search.hpp"

namespace hlbvh {
namespace {

// Ranges of sorted codes that share their bits above `bit`: the first index with `bit` set must
// be std::partition_point's, for every length and every place of the split, none and all included.
TEST(SplitSearch, FindBitSplitIsThePartitionPoint) {
  std::mt19937_64 rng(41);
  for (int trial = 0; trial < 20000; ++trial) {
    const int bit = static_cast<int>(rng() % 63);
    const std::uint32_t n = 1 + static_cast<std::uint32_t>(rng() % 70);
    const std::uint32_t ones = static_cast<std::uint32_t>(rng() % (n + 1));
    const std::uint64_t above = (rng() >> (bit + 1)) << (bit + 1);
    const std::uint64_t below_mask = (std::uint64_t{1} << bit) - 1;
    std::vector<std::uint64_t> codes(n + 2, ~0ull);  // guards: never read
    for (std::uint32_t i = 0; i < n; ++i)
      codes[1 + i] = above | (i >= n - ones ? std::uint64_t{1} << bit : 0u) | (rng() & below_mask);
    std::sort(codes.begin() + 1, codes.begin() + 1 + n);
    const auto first = codes.begin() + 1, last = first + n;
    const auto want = static_cast<std::uint32_t>(
        std::partition_point(first, last, [&](std::uint64_t c) { return ((c >> bit) & 1u) == 0; }) - codes.begin());
    ASSERT_EQ(core::find_bit_split(codes.data(), 1u, 1u + n, bit), want) << "n " << n << " ones " << ones;
  }
}

// The split of a range is at the highest bit where its first and last codes differ.
TEST(SplitSearch, ChooseBitSplitUsesTheHighestDifferingBit) {
  std::mt19937 rng(7);
  for (int trial = 0; trial < 5000; ++trial) {
    const std::uint32_t n = 2 + rng() % 40;
    std::vector<std::uint32_t> codes(n);
    for (auto& c : codes) c = rng() % (1u << (1 + rng() % 30));
    std::sort(codes.begin(), codes.end());
    const core::SplitChoice sc = core::choose_bit_split(codes.data(), 0u, n);
    if (codes.front() == codes.back()) {
      EXPECT_FALSE(sc.found);
      continue;
    }
    ASSERT_TRUE(sc.found);
    const int bit = core::highest_bit(codes.front() ^ codes.back());
    EXPECT_EQ(sc.next_bit, bit - 1);
    ASSERT_GT(sc.split, 0u);
    ASSERT_LT(sc.split, n);
    EXPECT_EQ((codes[sc.split - 1] >> bit) & 1u, 0u);
    EXPECT_EQ((codes[sc.split] >> bit) & 1u, 1u);
  }
}

}  // namespace
}  // namespace hlbvh
