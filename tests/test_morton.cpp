// Morton codes: the host's table-driven spread equals the arithmetic one a device uses, and
// both put bit k of each axis at bit 3k (+2 for x, +1 for y) of the code; the size classes of
// extended codes sit below the cluster's position bits, the same on the host's SSE path.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <random>
#include <vector>

#include "core/cell_stretch.hpp"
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

#if HLBVH_PDEP_MORTON
TEST(Morton, BitDepositCodesEqualTheTableCodes) {
  // The bit-deposit loop runs wherever the CPU has BMI2 and PDEP is fast; its codes must be the
  // table's (and so a device's) bit for bit, for boxes inside, on and past the frame (clamped),
  // NaN centroids (cell 0), a stretched frame and size classes. Checked wherever BMI2 exists,
  // fast or not.
  if (!core::cpu_has_bmi2()) GTEST_SKIP() << "this CPU has no BMI2";
  std::mt19937 rng(11);
  std::uniform_real_distribution<float> coord(-3.0f, 5.0f), size(0.0f, 0.5f);
  std::vector<core::Aabb> boxes(20001);
  for (std::size_t i = 0; i < boxes.size(); ++i) {
    core::Aabb& b = boxes[i];
    b.lo = {coord(rng), coord(rng), coord(rng)};
    b.hi = {b.lo.x + size(rng), b.lo.y + size(rng), b.lo.z + size(rng)};
    if (i % 7 == 0) b.hi = b.lo;
    if (i % 1001 == 0) b.lo.y = b.hi.y = std::nanf("");
  }
  const int stretch[3] = {0, 2, 1};
  const core::Aabb bounds{{-1.0f, 0.5f, -2.0f}, {4.0f, 2.0f, 3.0f}};
  for (const core::MortonFrame& frame :
       {core::make_morton_frame(bounds), core::make_morton_frame(bounds, {}, stretch),
        core::make_morton_frame(bounds, core::make_size_field(63, 20, 1)),
        core::make_morton_frame(bounds, core::make_size_field(63, 15, 2), stretch),
        core::make_morton_frame(bounds, core::make_size_field(63, 18, 3))}) {
    std::vector<std::uint64_t> codes(boxes.size(), ~0ull);
    core::detail::morton63_pdep(boxes.data(), codes.data(), static_cast<std::uint32_t>(boxes.size() - 1), frame);
    for (std::size_t i = 0; i + 1 < boxes.size(); ++i)
      ASSERT_EQ(codes[i], core::morton_code_of_box<std::uint64_t>(boxes[i], frame)) << i;
    EXPECT_EQ(codes.back(), ~0ull) << "wrote past n";
  }
}
#endif

TEST(Morton, SizeClassesAreSetByTheCellAboveThem) {
  // 20 cluster bits, 2 of them the class: 18 position bits above, cells of 2^-6 of the
  // extent, so the classes are boxes of at least 4 cells, 2 to 4, 1 to 2, and smaller.
  const core::SizeField field = core::make_size_field(63, 20, 2);
  EXPECT_EQ(field.bits, 2);
  EXPECT_EQ(field.shift, 43);
  const core::MortonFrame frame = core::make_morton_frame({{0, 0, 0}, {1, 1, 1}}, field);
  const float cell = 1.0f / 64.0f;
  auto class_of_edge = [&](float edge) { return core::size_class(0.5f * edge, frame); };
  EXPECT_EQ(class_of_edge(1.0f), 0u);
  EXPECT_EQ(class_of_edge(4.0f * cell), 0u);
  EXPECT_EQ(class_of_edge(3.99f * cell), 1u);
  EXPECT_EQ(class_of_edge(2.0f * cell), 1u);
  EXPECT_EQ(class_of_edge(1.99f * cell), 2u);
  EXPECT_EQ(class_of_edge(cell), 2u);
  EXPECT_EQ(class_of_edge(0.99f * cell), 3u);
  EXPECT_EQ(class_of_edge(0.0f), 3u);
  EXPECT_EQ(class_of_edge(1e30f), 0u);
  EXPECT_EQ(core::make_size_field(63, 20, 0).bits, 0);
  // One bit: boxes of at least two cells, and the rest.
  const core::MortonFrame one = core::make_morton_frame({{0, 0, 0}, {1, 1, 1}}, core::make_size_field(63, 19, 1));
  EXPECT_EQ(core::size_class(0.5f * 2.0f * cell, one), 0u);
  EXPECT_EQ(core::size_class(0.5f * 1.99f * cell, one), 1u);
  EXPECT_EQ(core::size_class(0.0f, one), 1u);
}

TEST(Morton, SizeClassSitsBelowThePositionBitsOfTheCluster) {
  const core::SizeField field = core::make_size_field(63, 20, 2);
  std::mt19937_64 rng(3);
  for (int i = 0; i < 1000; ++i) {
    const std::uint64_t plain = rng() >> 1;  // 63 bits
    const std::uint32_t cls = static_cast<std::uint32_t>(i & 3);
    const std::uint64_t code = core::insert_size_class(plain, cls, field);
    ASSERT_EQ(code >> 45, plain >> 45) << i;           // the 18 position bits of the cell
    ASSERT_EQ((code >> 43) & 3u, cls) << i;            // then the class
    ASSERT_EQ(code & ((1ull << 43) - 1), (plain & ((1ull << 45) - 1)) >> 2) << i;  // then the rest
    ASSERT_LT(code, 1ull << 63) << i;
  }
  // 30-bit codes: 9 cluster bits, 3 of them the class.
  const core::SizeField f30 = core::make_size_field(30, 9, 3);
  const std::uint32_t plain30 = (1u << 30) - 1;
  const std::uint32_t code30 = core::insert_size_class(plain30, 5u, f30);
  EXPECT_EQ(code30 >> 24, 63u);
  EXPECT_EQ((code30 >> 21) & 7u, 5u);
  EXPECT_EQ(code30 & ((1u << 21) - 1), (1u << 21) - 1);
}

TEST(Morton, ExtendedCodeOfABoxIsItsCentroidCodeWithItsSizeClass) {
  // The host's SSE path takes the largest half extent lane-wise; it must give the scalar
  // result bit for bit, boxes of every size class and points included.
  std::mt19937 rng(11);
  std::uniform_real_distribution<float> coord(-3.0f, 5.0f), unit(0.0f, 1.0f);
  const core::Aabb bounds{{-1.0f, 0.5f, -2.0f}, {4.0f, 2.0f, 3.0f}};
  for (int bits = 1; bits <= 3; ++bits) {
    const core::MortonFrame f63 = core::make_morton_frame(bounds, core::make_size_field(63, 20, bits));
    const core::MortonFrame f30 = core::make_morton_frame(bounds, core::make_size_field(30, 12, bits));
    for (int i = 0; i < 30000; ++i) {
      core::Aabb b;
      b.lo = {coord(rng), coord(rng), coord(rng)};
      const float scale = std::ldexp(1.0f, -static_cast<int>(rng() % 12));  // extents from 2^-12 to 1
      b.hi = {b.lo.x + scale * unit(rng), b.lo.y + scale * unit(rng), b.lo.z + scale * unit(rng)};
      if (i % 9 == 0) b.hi = b.lo;
      const core::Vec3 h = core::half_extent(b.lo, b.hi);
      const float half_max = std::max(h.x, std::max(h.y, h.z));
      const std::uint64_t want63 =
          core::insert_size_class(core::morton63(core::centroid(b), f63), core::size_class(half_max, f63), f63.size);
      const std::uint32_t want30 =
          core::insert_size_class(core::morton30(core::centroid(b), f30), core::size_class(half_max, f30), f30.size);
      ASSERT_EQ(core::morton_code_of_box<std::uint64_t>(b, f63), want63) << bits << " " << i;
      ASSERT_EQ(core::morton_code_of_box<std::uint32_t>(b, f30), want30) << bits << " " << i;
    }
  }
}

TEST(CellStretch, ExtentLogsAreExponentsBelowTheLongestFlooredAtMinusEight) {
  core::ExtentLogSum s = core::empty_extent_log_sum();
  core::add_extent_logs(s, {{0, 0, 0}, {1.0f, 4.0f, 1.5f}});  // exponents 0, 2, 0: -2, 0, -2
  EXPECT_EQ(s.count, 1u);
  EXPECT_EQ(s.sum[0], -2);
  EXPECT_EQ(s.sum[1], 0);
  EXPECT_EQ(s.sum[2], -2);
  core::add_extent_logs(s, {{0, 0, 0}, {2.0f, 0.0f, 1e-30f}});  // flat and nearly flat: -8
  EXPECT_EQ(s.sum[0], -2);
  EXPECT_EQ(s.sum[1], -8);
  EXPECT_EQ(s.sum[2], -10);
  core::add_extent_logs(s, {{1, 1, 1}, {1, 1, 1}});  // a point: every axis its own longest
  EXPECT_EQ(s.count, 3u);
  EXPECT_EQ(s.sum[1], -8);
}

TEST(CellStretch, OnlyAxesWellAboveTheMiddleOneAreStretched) {
  auto stretch = [](std::int64_t x, std::int64_t y, std::int64_t z, std::uint32_t n) {
    int k[3];
    core::cell_stretch({{x, y, z}, n}, k);
    return std::vector<int>{k[0], k[1], k[2]};
  };
  using V = std::vector<int>;
  EXPECT_EQ(stretch(-20, 0, -20, 10), (V{0, 2, 0}));     // y's mean 2 above: 4x longer cells
  EXPECT_EQ(stretch(-20, -12, -20, 10), (V{0, 1, 0}));   // 0.8 above: rounds up from 0.75
  EXPECT_EQ(stretch(-200, -126, -200, 100), (V{0, 0, 0}));  // 0.74 above: cubic
  EXPECT_EQ(stretch(-100, -25, -100, 100), (V{0, 1, 0}));   // exactly 0.75
  EXPECT_EQ(stretch(-80, 0, -80, 10), (V{0, 3, 0}));     // capped at kMaxCellStretch
  EXPECT_EQ(stretch(0, -80, 0, 10), (V{0, 0, 0}));       // a flat axis: the others never stretch
  EXPECT_EQ(stretch(-30, -10, 0, 10), (V{0, 0, 1}));     // above the middle, not the shortest
  EXPECT_EQ(stretch(5, 5, 5, 0), (V{0, 0, 0}));          // no sample
}

TEST(CellStretch, AStretchedAxisLosesItsTopBitsAndTheOthersKeepTheirCells) {
  const core::Aabb bounds{{0, 0, 0}, {1, 1, 1}};
  const int k[3] = {0, 2, 0};
  const core::MortonFrame cubic = core::make_morton_frame(bounds);
  const core::MortonFrame fitted = core::make_morton_frame(bounds, {}, k);
  EXPECT_EQ(fitted.inv_half.x, cubic.inv_half.x);
  EXPECT_EQ(fitted.inv_half.y, cubic.inv_half.y / 4.0f);
  std::mt19937 rng(5);
  std::uniform_real_distribution<float> unit(0.0f, 1.0f);
  const std::uint64_t y_bits = spread_by_loop((1u << 21) - 1) << 1;
  const std::uint64_t y_top = spread_by_loop(3u << 19) << 1;  // y's two highest bits
  for (int i = 0; i < 10000; ++i) {
    const core::Vec3 p{unit(rng), unit(rng), unit(rng)};
    const std::uint64_t c = core::morton63(p, cubic), f = core::morton63(p, fitted);
    ASSERT_EQ(f & ~y_bits, c & ~y_bits);  // x and z cells unchanged
    ASSERT_EQ(f & y_top, 0u);
    ASSERT_EQ(core::morton63({0.0f, p.y, 0.0f}, fitted) >> 1, spread_by_loop(core::quantize(p.y, 0.0f, 2.0f, 21) >> 2));
  }
  // Size classes keep the cubic scale.
  const core::MortonFrame sized_cubic = core::make_morton_frame(bounds, core::make_size_field(63, 20, 2));
  const core::MortonFrame sized_fitted = core::make_morton_frame(bounds, core::make_size_field(63, 20, 2), k);
  for (float h : {0.3f, 0.02f, 0.004f, 1e-5f}) EXPECT_EQ(core::size_class(h, sized_fitted), core::size_class(h, sized_cubic));
}

}  // namespace
}  // namespace hlbvh
