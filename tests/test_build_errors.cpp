// Bad input and bad options: a clear error or a documented, counted exclusion.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <vector>

#if defined(__SSE__)
#include <xmmintrin.h>
#endif

#include "hlbvh/hlbvh.hpp"
#include "support/scenes.hpp"

namespace hlbvh {
namespace {

constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();
constexpr float kInf = std::numeric_limits<float>::infinity();

TEST(BuildErrors, NanAndInfTrianglesAreExcludedAndCounted) {
  test::Scene s = test::uniform_scene(500, 1);
  s.vertices[3 * 10 + 1] = kNaN;   // triangle 3
  s.vertices[9 * 100 + 5] = kInf;  // triangle 100
  s.vertices[9 * 200 + 0] = -kInf; // triangle 200
  const Bvh bvh = build(s.view());
  EXPECT_EQ(bvh.stats.excluded, 3u);
  EXPECT_EQ(bvh.prim_order.size(), 497u);
  for (std::uint32_t p : bvh.prim_order) EXPECT_TRUE(p != 3 && p != 100 && p != 200);
  EXPECT_TRUE(validate(bvh, s.view()).ok);
}

// Node ids reach three times the primitive count, and child slots twice an id, in 32-bit words
// with a flag bit (pipeline/build_params.hpp): the limit is checked before any input is read,
// so views that claim more than the limit over a few floats are safe to pass.
TEST(BuildErrors, MorePrimitivesThanTheLimitIsAClearError) {
  const float dummy[9] = {};
  const std::uint32_t tri[3] = {0, 1, 2};
  auto expect_limit = [](auto&& call, const char* what) {
    try {
      call();
      FAIL() << "expected InvalidInput for " << what;
    } catch (const InvalidInput& e) {
      const std::string msg = e.what();
      EXPECT_NE(msg.find(what), std::string::npos) << msg;
      EXPECT_NE(msg.find(std::to_string((std::size_t{1} << 28) - 1)), std::string::npos) << msg;
    }
  };
  expect_limit([&] { (void)build_boxes(BoxesView{dummy, dummy, std::size_t{1} << 28}); }, "too many boxes");
  expect_limit([&] { (void)build(TriangleMeshView{dummy, 3, tri, std::size_t{1} << 28}); }, "too many triangles");
}

#if defined(__SSE__)
// A caller whose thread flushes subnormal results to zero (MXCSR FTZ: -ffast-math programs,
// many game engines): boxes are still exact, since -0 is made +0 by its bits and not by an
// addition that would flush a subnormal coordinate (core::canonical_zero).
TEST(BuildErrors, SubnormalCoordinatesUnderFlushToZeroStayInTheirBoxes) {
  const std::size_t n = 300;
  std::vector<float> lo(3 * n), hi(3 * n), vertices(9 * n);
  for (std::size_t i = 0; i < 3 * n; ++i) {
    const float v = static_cast<float>(static_cast<int>(i % 97) - 48) * 1e-41f;  // subnormal or 0
    lo[i] = v;
    hi[i] = v + 5e-42f;
    for (int k = 0; k < 3; ++k) vertices[3 * i + k] = v + static_cast<float>(k) * 3e-42f;
  }
  ASSERT_NE(lo[3], 0.0f);
  ASSERT_LT(std::fabs(lo[3]), std::numeric_limits<float>::min());  // really subnormal
  const BoxesView boxes{lo.data(), hi.data(), n};
  const TriangleMeshView mesh{vertices.data(), 3 * n, nullptr, 0};
  Options o;
  o.threads = 1;
  const unsigned csr = _mm_getcsr();
  _mm_setcsr(csr | _MM_FLUSH_ZERO_ON);
  const Bvh b = build_boxes(boxes, o);
  const Bvh t = build(mesh, o);
  _mm_setcsr(csr);
  const ValidationResult vb = validate(b, boxes), vt = validate(t, mesh);
  EXPECT_TRUE(vb.ok) << vb.message;
  EXPECT_TRUE(vt.ok) << vt.message;
}
#endif

TEST(BuildErrors, IndexOutOfRangeNamesTheTriangle) {
  test::Scene s = test::grid_scene(6, 6, 2);
  s.indices[3 * 23 + 2] = 1000;
  s.indices[3 * 40 + 0] = 2000;
  try {
    (void)build(s.view());
    FAIL() << "expected InvalidInput";
  } catch (const InvalidInput& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find("triangle 23"), std::string::npos) << msg;
    EXPECT_NE(msg.find("1000"), std::string::npos) << msg;
  }
}

TEST(BuildErrors, EmptyInputGivesAnEmptyBvh) {
  const Bvh bvh = build(TriangleMeshView{});
  EXPECT_TRUE(bvh.empty());
  EXPECT_TRUE(bvh.prim_order.empty());
  EXPECT_EQ(bvh.stats.excluded, 0u);
  EXPECT_TRUE(validate(bvh, TriangleMeshView{}).ok);
  const Bvh boxes = build_boxes(BoxesView{});
  EXPECT_TRUE(boxes.empty());
}

TEST(BuildErrors, AllInvalidGivesAnEmptyBvhWithEveryPrimitiveExcluded) {
  test::Scene s = test::uniform_scene(50, 2);
  for (std::size_t t = 0; t < 50; ++t) s.vertices[9 * t] = kNaN;
  const Bvh bvh = build(s.view());
  EXPECT_TRUE(bvh.empty());
  EXPECT_EQ(bvh.stats.excluded, 50u);
  EXPECT_TRUE(validate(bvh, s.view()).ok);
}

TEST(BuildErrors, OneTriangleIsOneLeaf) {
  const test::Scene s = test::uniform_scene(1, 3);
  const Bvh bvh = build(s.view());
  ASSERT_EQ(bvh.nodes.size(), 1u);
  EXPECT_TRUE(is_leaf(bvh.nodes[0]));
  EXPECT_EQ(leaf_count(bvh.nodes[0]), 1u);
  EXPECT_EQ(bvh.prim_order, OutputVector<std::uint32_t>{0});
}

TEST(BuildErrors, DegenerateTrianglesAreKept) {
  const test::Scene s = test::degenerate_scene(300, 4);
  const Bvh bvh = build(s.view());
  EXPECT_EQ(bvh.stats.excluded, s.triangle_count() - s.valid_count());
  EXPECT_EQ(bvh.prim_order.size(), s.valid_count());
  EXPECT_TRUE(validate(bvh, s.view()).ok);
}

TEST(BuildErrors, InvertedBoxesAreExcluded) {
  const std::vector<float> lo = {0, 0, 0, 1, 1, 1, 5, 5, 5}, hi = {1, 1, 1, 0, 2, 2, 6, 6, 6};
  const BoxesView view{lo.data(), hi.data(), 3};
  const Bvh bvh = build_boxes(view);
  EXPECT_EQ(bvh.stats.excluded, 1u);
  EXPECT_EQ(bvh.prim_order.size(), 2u);
  EXPECT_TRUE(validate(bvh, view).ok);
}

TEST(BuildErrors, SoupWithPartialTriangleIsRejected) {
  const std::vector<float> v(3 * 7, 0.0f);
  EXPECT_THROW((void)build(TriangleMeshView{v.data(), 7, nullptr, 0}), InvalidInput);
  EXPECT_THROW((void)build(TriangleMeshView{nullptr, 3, nullptr, 0}), InvalidInput);
}

TEST(BuildErrors, OptionsThatCannotBeHonouredAreErrors) {
  const test::Scene s = test::uniform_scene(10, 5);
  auto bad = [&](auto change) {
    Options o;
    change(o);
    EXPECT_THROW((void)build(s.view(), o), InvalidOption);
  };
  bad([](Options& o) { o.morton_bits = 32; });
  bad([](Options& o) { o.cluster_bits = 64; });
  bad([](Options& o) {
    o.morton_bits = 30;
    o.cluster_bits = 31;
  });
  bad([](Options& o) { o.cluster_bits = -1; });
  bad([](Options& o) { o.extra_cluster_bits = -1; });
  bad([](Options& o) { o.extra_cluster_bits = 5; });
  bad([](Options& o) { o.size_bits = -1; });
  bad([](Options& o) { o.size_bits = 4; });
  bad([](Options& o) { o.sah_bins = 1; });
  bad([](Options& o) { o.sah_bins = 65; });
  bad([](Options& o) { o.max_leaf_size = 0; });
  bad([](Options& o) { o.max_leaf_size = 5000; });
  bad([](Options& o) { o.traversal_cost = -1; });
  bad([](Options& o) { o.intersection_cost = std::numeric_limits<float>::quiet_NaN(); });
  bad([](Options& o) { o.threads = -2; });
  EXPECT_THROW((void)parse_preset("turbo"), InvalidOption);
  EXPECT_EQ(preset_options(Preset::balanced).cluster_bits, Options{}.cluster_bits);
}

TEST(BuildErrors, LeafSizeBoundHoldsForManyPrimitivesAtOnePoint) {
  const test::Scene s = test::one_point_scene(5000, 6);
  for (int leaf : {1, 4, 8}) {
    Options o;
    o.max_leaf_size = leaf;
    const Bvh bvh = build(s.view(), o);
    ASSERT_TRUE(validate(bvh, s.view()).ok);
    for (const Node& n : bvh.nodes)
      if (is_leaf(n)) ASSERT_LE(leaf_count(n), static_cast<std::uint32_t>(leaf));
  }
}

}  // namespace
}  // namespace hlbvh
