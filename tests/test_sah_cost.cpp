// sah_cost on tiny trees whose cost is computed by hand.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>

#include "hlbvh/bvh.hpp"

namespace {

using hlbvh::kLeafFlag;

hlbvh::Node box(float x0, float y0, float z0, float x1, float y1, float z1, std::uint32_t a,
                std::uint32_t b) {
  return hlbvh::Node{{x0, y0, z0}, {x1, y1, z1}, a, b};
}

// Root over two leaves with the given boxes and counts.
hlbvh::Bvh two_leaves(const hlbvh::Node& root, hlbvh::Node left, hlbvh::Node right,
                      std::uint32_t left_count, std::uint32_t right_count) {
  hlbvh::Bvh bvh;
  hlbvh::Node r = root;
  r.a = 1;
  r.b = 2;
  left.a = 0;
  left.b = kLeafFlag | left_count;
  right.a = left_count;
  right.b = kLeafFlag | right_count;
  bvh.nodes = {r, left, right};
  for (std::uint32_t i = 0; i < left_count + right_count; ++i) bvh.prim_order.push_back(i);
  return bvh;
}

TEST(SahCost, EmptyIsZero) { EXPECT_EQ(hlbvh::sah_cost(hlbvh::Bvh{}), 0.0); }

TEST(SahCost, SingleLeafCostsItsCount) {
  hlbvh::Bvh bvh;
  bvh.nodes = {box(0, 0, 0, 1, 2, 3, 0, kLeafFlag | 5)};
  bvh.prim_order = {0, 1, 2, 3, 4};
  EXPECT_DOUBLE_EQ(hlbvh::sah_cost(bvh), 5.0);
}

TEST(SahCost, RootWithTwoLeaves) {
  // Root [0,2]x[0,1]x[0,1]: half area 2+1+2 = 5. Each leaf a unit cube: half area 3, ratio 0.6.
  // Cost = 1 (root) + 2 * 0.6 + 3 * 0.6 = 4.
  const hlbvh::Bvh bvh = two_leaves(box(0, 0, 0, 2, 1, 1, 0, 0), box(0, 0, 0, 1, 1, 1, 0, 0),
                                    box(1, 0, 0, 2, 1, 1, 0, 0), 2, 3);
  EXPECT_NEAR(hlbvh::sah_cost(bvh), 4.0, 1e-12);
}

TEST(SahCost, SmallerChildBoxesCostLess) {
  // Same counts, but the right leaf shrinks to [1,2]x[0,1]x[0,0.5]: half area 0.5+0.5+1 = 2.
  // Cost = 1 + 2 * 3/5 + 3 * 2/5 = 3.4.
  const hlbvh::Bvh bvh = two_leaves(box(0, 0, 0, 2, 1, 1, 0, 0), box(0, 0, 0, 1, 1, 1, 0, 0),
                                    box(1, 0, 0, 2, 1, 0.5f, 0, 0), 2, 3);
  EXPECT_NEAR(hlbvh::sah_cost(bvh), 3.4, 1e-12);
}

TEST(SahCost, FlatRootStillUsesAreas) {
  // Everything in the plane z = 0: root half area 2*1 = 2, each leaf 1, ratio 0.5.
  const hlbvh::Bvh bvh = two_leaves(box(0, 0, 0, 2, 1, 0, 0, 0), box(0, 0, 0, 1, 1, 0, 0, 0),
                                    box(1, 0, 0, 2, 1, 0, 0, 0), 1, 1);
  EXPECT_NEAR(hlbvh::sah_cost(bvh), 2.0, 1e-12);
}

TEST(SahCost, ZeroRootAreaCountsEveryNodeWithRatioOne) {
  // All primitives at one point: inner nodes + sum of leaf sizes = 1 + 1 + 2.
  const hlbvh::Node p = box(3, 3, 3, 3, 3, 3, 0, 0);
  const double point = hlbvh::sah_cost(two_leaves(p, p, p, 1, 2));
  EXPECT_TRUE(std::isfinite(point));
  EXPECT_DOUBLE_EQ(point, 4.0);
  // On one line the area is 0 as well.
  const double line = hlbvh::sah_cost(two_leaves(box(0, 0, 0, 5, 0, 0, 0, 0),
                                                 box(0, 0, 0, 2, 0, 0, 0, 0),
                                                 box(2, 0, 0, 5, 0, 0, 0, 0), 2, 2));
  EXPECT_DOUBLE_EQ(line, 5.0);
}

TEST(SahCost, HugeCoordinatesStayFinite) {
  // Extents of 6e38 overflow float but not double. Root half area 3 * 36e76 = 108e76; each leaf
  // is half of it along x: 18e76 + 36e76 + 18e76 = 72e76, ratio 2/3.
  const float m = 3e38f;
  const hlbvh::Bvh bvh = two_leaves(box(-m, -m, -m, m, m, m, 0, 0), box(-m, -m, -m, 0, m, m, 0, 0),
                                    box(0, -m, -m, m, m, m, 0, 0), 1, 1);
  const double cost = hlbvh::sah_cost(bvh);
  EXPECT_TRUE(std::isfinite(cost));
  EXPECT_NEAR(cost, 1.0 + 2.0 / 3.0 + 2.0 / 3.0, 1e-12);
}

}  // namespace
