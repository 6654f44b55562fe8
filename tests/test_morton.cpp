// Morton codes: the host's table-driven spread equals the arithmetic one a device uses, and
// both put bit k of each axis at bit 3k (+2 for x, +1 for y) of the code.
#include <gtest/gtest.h>

#include <cstdint>
#include <random>

#include "core/morton.hpp"

namespace hlbvh {
namespace {

std::uint64_t spread_by_loop(std::uint32_t v) {
  std::uint64_t r = 0;
  for (int k = 0; k < 21; ++k) r |= std::uint64_t{(v >> k) & 1u} << (3 * k);
  return r;
}

TEST(Morton, TableSpreadEqualsArithmeticSpreadForEvery21BitValue) {
  for (std::uint32_t v = 0; v < (1u << 21); ++v) {
    const std::uint64_t arithmetic = core::spread_bits_21(v);
    ASSERT_EQ(core::spread_21(v), arithmetic) << "value " << v;
    if (v % 4099 == 0 || v == (1u << 21) - 1) ASSERT_EQ(arithmetic, spread_by_loop(v)) << "value " << v;
  }
}

TEST(Morton, Code63InterleavesTheThreeCellsXHighest) {
  const core::Aabb bounds{{0.0f, 0.0f, 0.0f}, {1.0f, 1.0f, 1.0f}};
  const core::MortonFrame frame = core::make_morton_frame(bounds);
  // Cell of each axis: floor(c * 2^21) clamped to 2^21 - 1.
  const core::Vec3 p{0.75f, 0.25f, 1.0f};
  const std::uint32_t x = 3u << 19, y = 1u << 19, z = (1u << 21) - 1;
  const std::uint64_t expected = spread_by_loop(x) << 2 | spread_by_loop(y) << 1 | spread_by_loop(z);
  EXPECT_EQ(core::morton63(p, frame), expected);
  EXPECT_EQ(core::morton63({0.0f, 0.0f, 0.0f}, frame), 0u);
}

TEST(Morton, CodeOfABoxIsTheCodeOfItsCentroid) {
  // The host computes the centroid and the cells lane-wise (SSE2); the result must be the
  // scalar one bit for bit, inside the bounds, on them, and past them (clamped).
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> coord(-3.0f, 5.0f), size(0.0f, 0.5f);
  const core::Aabb bounds{{-1.0f, 0.5f, -2.0f}, {4.0f, 2.0f, 3.0f}};
  const core::MortonFrame frame = core::make_morton_frame(bounds);
  for (int i = 0; i < 100000; ++i) {
    core::Aabb b;
    b.lo = {coord(rng), coord(rng), coord(rng)};
    b.hi = {b.lo.x + size(rng), b.lo.y + size(rng), b.lo.z + size(rng)};
    if (i % 7 == 0) b.hi = b.lo;
    ASSERT_EQ(core::morton_code_of_box<std::uint64_t>(b, frame), core::morton63(core::centroid(b), frame)) << i;
    ASSERT_EQ(core::morton_code_of_box<std::uint32_t>(b, frame), core::morton30(core::centroid(b), frame)) << i;
  }
  const core::MortonFrame flat = core::make_morton_frame({{1.0f, 1.0f, 1.0f}, {1.0f, 1.0f, 1.0f}});
  const core::Aabb at{{1.0f, 1.0f, 1.0f}, {1.0f, 1.0f, 1.0f}};
  EXPECT_EQ(core::morton_code_of_box<std::uint64_t>(at, flat), 0u);
}

}  // namespace
}  // namespace hlbvh
