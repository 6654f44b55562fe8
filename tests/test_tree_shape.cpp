// tree_shape: counts, depth and leaf-size histogram of small and very deep trees.
#include <gtest/gtest.h>

#include <cstdint>
#include <map>

#include "hlbvh/bvh.hpp"
#include "hlbvh/errors.hpp"

namespace {

using hlbvh::kLeafFlag;

hlbvh::Node inner(std::uint32_t left, std::uint32_t right) {
  return hlbvh::Node{{0, 0, 0}, {1, 1, 1}, left, right};
}
hlbvh::Node leaf(std::uint32_t first, std::uint32_t count) {
  return hlbvh::Node{{0, 0, 0}, {1, 1, 1}, first, kLeafFlag | count};
}

TEST(TreeShape, Empty) {
  const hlbvh::TreeShape s = hlbvh::tree_shape(hlbvh::Bvh{});
  EXPECT_EQ(s.nodes, 0u);
  EXPECT_EQ(s.leaves, 0u);
  EXPECT_EQ(s.max_depth, 0u);
  EXPECT_TRUE(s.leaf_size_histogram.empty());
}

TEST(TreeShape, SingleLeaf) {
  hlbvh::Bvh bvh;
  bvh.nodes = {leaf(0, 3)};
  const hlbvh::TreeShape s = hlbvh::tree_shape(bvh);
  EXPECT_EQ(s.nodes, 1u);
  EXPECT_EQ(s.leaves, 1u);
  EXPECT_EQ(s.max_depth, 0u);
  EXPECT_EQ(s.leaf_size_histogram, (std::map<std::uint32_t, std::size_t>{{3, 1}}));
}

TEST(TreeShape, SmallTree) {
  //        0
  //      1   4
  //     2 3
  hlbvh::Bvh bvh;
  bvh.nodes = {inner(1, 4), inner(2, 3), leaf(0, 1), leaf(1, 2), leaf(3, 2)};
  const hlbvh::TreeShape s = hlbvh::tree_shape(bvh);
  EXPECT_EQ(s.nodes, 5u);
  EXPECT_EQ(s.leaves, 3u);
  EXPECT_EQ(s.max_depth, 2u);
  EXPECT_EQ(s.leaf_size_histogram, (std::map<std::uint32_t, std::size_t>{{1, 1}, {2, 2}}));
}

TEST(TreeShape, VeryDeepTreeDoesNotRecurse) {
  // A caterpillar: inner node i has a leaf at i+1 and the next inner node at i+2.
  constexpr std::uint32_t kDepth = 300000;
  hlbvh::Bvh bvh;
  for (std::uint32_t d = 0; d < kDepth; ++d) {
    const auto i = static_cast<std::uint32_t>(bvh.nodes.size());
    bvh.nodes.push_back(inner(i + 1, i + 2));
    bvh.nodes.push_back(leaf(d, 1));
  }
  bvh.nodes.push_back(leaf(kDepth, 4));
  const hlbvh::TreeShape s = hlbvh::tree_shape(bvh);
  EXPECT_EQ(s.nodes, 2u * kDepth + 1);
  EXPECT_EQ(s.leaves, kDepth + 1u);
  EXPECT_EQ(s.max_depth, kDepth);
  EXPECT_EQ(s.leaf_size_histogram,
            (std::map<std::uint32_t, std::size_t>{{1, kDepth}, {4, 1}}));
}

TEST(TreeShape, BrokenTreesThrowInsteadOfCrashing) {
  hlbvh::Bvh out_of_range;
  out_of_range.nodes = {inner(1, 7), leaf(0, 1)};
  EXPECT_THROW((void)hlbvh::tree_shape(out_of_range), hlbvh::InvalidInput);
  hlbvh::Bvh cycle;
  cycle.nodes = {inner(1, 0), leaf(0, 1)};
  EXPECT_THROW((void)hlbvh::tree_shape(cycle), hlbvh::InvalidInput);
}

}  // namespace
