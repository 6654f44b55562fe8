// closest_points(): equal to a brute-force loop with the same point-triangle function (exact
// float compare), the tie rule, max_distance, NaN points, box trees with a callback, errors.
#include <gtest/gtest.h>

#include <array>

#include <cmath>
#include <cstdint>
#include <limits>
#include <random>
#include <vector>

#include "hlbvh/hlbvh.hpp"
#include "hlbvh/query.hpp"
#include "support/query_brute.hpp"
#include "support/scenes.hpp"

namespace hlbvh {
namespace {

constexpr float kInf = std::numeric_limits<float>::infinity();

// Points near the scene: in its box grown by half, on its vertices, on its triangles.
std::vector<float> query_points(const test::Scene& s, int count, std::uint32_t seed) {
  std::mt19937 gen(seed);
  float lo[3] = {-1, -1, -1}, hi[3] = {1, 1, 1};
  bool first = true;
  for (std::size_t t = 0; t < s.triangle_count(); ++t) {
    if (!s.valid(t)) continue;
    for (int j = 0; j < 3; ++j) {
      for (int k = 0; k < 3; ++k) {
        const float x = s.vertex(t, j)[k];
        lo[k] = first ? x : std::min(lo[k], x);
        hi[k] = first ? x : std::max(hi[k], x);
      }
      first = false;
    }
  }
  std::vector<float> pts;
  for (int i = 0; i < count; ++i) {
    const std::size_t t = s.triangle_count() ? gen() % s.triangle_count() : 0;
    const int kind = i % 4;
    for (int k = 0; k < 3; ++k) {
      const float c = lo[k] * 0.5f + hi[k] * 0.5f, h = hi[k] * 0.5f - lo[k] * 0.5f;
      float x = c + std::uniform_real_distribution<float>(-1.5f, 1.5f)(gen) * (h > 0 ? h : 1.0f);
      if (kind == 1 && s.triangle_count() && s.valid(t)) x = s.vertex(t, 0)[k];  // on a vertex
      if (kind == 2 && s.triangle_count() && s.valid(t))                         // on the face
        x = (s.vertex(t, 0)[k] + s.vertex(t, 1)[k] + s.vertex(t, 2)[k]) / 3.0f;
      pts.push_back(x);
    }
    if (i % 50 == 49) pts[pts.size() - 1 - gen() % 3] = std::numeric_limits<float>::quiet_NaN();
  }
  return pts;
}

::testing::AssertionResult same_point(const ClosestPoint& got, const ClosestPoint& want) {
  bool ok = got.prim == want.prim && test::same_float(got.distance, want.distance) && test::same_float(got.u, want.u) &&
            test::same_float(got.v, want.v);
  for (int k = 0; k < 3; ++k) ok = ok && test::same_float(got.point[k], want.point[k]);
  if (ok) return ::testing::AssertionSuccess();
  return ::testing::AssertionFailure() << "got (d " << got.distance << ", prim " << got.prim << ") want (d "
                                       << want.distance << ", prim " << want.prim << ")";
}

void expect_points_match(const Bvh& bvh, const test::Scene& s, const std::vector<float>& pts, float max_distance,
                         std::size_t& found, const QueryOptions& options = {}) {
  const std::size_t n = pts.size() / 3;
  std::vector<ClosestPoint> got(n);
  std::vector<std::uint32_t> per(n);
  QueryStats stats;
  stats.nodes_per_query = per.data();
  closest_points(bvh, s.view(), pts.data(), n, max_distance, got.data(), &stats, options);
  std::uint64_t sum = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const ClosestPoint want = test::brute_closest(s, &pts[3 * i], max_distance);
    ASSERT_TRUE(same_point(got[i], want)) << "point " << i;
    if (want.prim != kNoPrim) {
      ASSERT_LE(want.distance, max_distance);
      ++found;
    }
    sum += per[i];
  }
  EXPECT_EQ(stats.nodes_visited, sum);
}

TEST(QueryClosestPoint, MatchBruteForceOnPropertyScenes) {
  std::size_t found = 0, total = 0;
  std::uint32_t seed = 3;
  for (const test::Scene& s : test::property_scenes(300, 808)) {
    SCOPED_TRACE(s.name);
    const std::vector<float> pts = query_points(s, 40, ++seed);
    for (const Bvh& bvh : {build(s.view()), build_sweep(s.view())}) {
      expect_points_match(bvh, s, pts, kInf, found);
      if (HasFatalFailure()) return;
      total += pts.size() / 3;
    }
  }
  EXPECT_GT(found, total / 2);
}

TEST(QueryClosestPoint, MaxDistanceCutsOff) {
  const test::Scene s = test::clustered_scene(2000, 12);
  const Bvh bvh = build(s.view());
  const std::vector<float> pts = query_points(s, 500, 5);
  std::size_t found_small = 0, found_large = 0, found_zero = 0;
  expect_points_match(bvh, s, pts, 0.05f, found_small);
  expect_points_match(bvh, s, pts, 5.0f, found_large);
  expect_points_match(bvh, s, pts, 0.0f, found_zero);
  EXPECT_GT(found_small, 0u);
  EXPECT_LT(found_small, found_large) << "the cut-off must drop some points";
  EXPECT_GT(found_zero, 0u) << "points on a triangle are at distance 0";
  // Exactly at the distance found: kept (closed bound).
  for (std::size_t i = 0; i < 100; ++i) {
    const ClosestPoint want = test::brute_closest(s, &pts[3 * i], kInf);
    if (want.prim == kNoPrim) continue;
    ClosestPoint got;
    closest_points(bvh, s.view(), &pts[3 * i], 1, want.distance, &got);
    ASSERT_EQ(got.prim, want.prim) << i;
  }
}

// Every triangle twice: equal distances, the smaller index wins.
TEST(QueryClosestPoint, TiesGoToTheSmallestPrimitive) {
  test::Scene s = test::uniform_scene(300, 2);
  const std::size_t n = s.triangle_count();
  std::vector<float> copy(s.vertices);
  s.vertices.insert(s.vertices.begin(), copy.begin(), copy.end());
  // Leaves listed backwards too: the larger index is met first, only the tie rule decides.
  Bvh reversed = build(s.view());
  for (const Node& nd : reversed.nodes) {
    if (is_leaf(nd))
      std::reverse(reversed.prim_order.begin() + leaf_first(nd),
                   reversed.prim_order.begin() + leaf_first(nd) + leaf_count(nd));
  }
  ASSERT_TRUE(validate(reversed, s.view()).ok);
  const std::vector<float> pts = query_points(s, 300, 9);
  std::size_t found = 0;
  for (const Bvh& bvh : {build(s.view()), reversed}) {
    std::vector<ClosestPoint> got(pts.size() / 3);
    closest_points(bvh, s.view(), pts.data(), got.size(), kInf, got.data());
    for (std::size_t i = 0; i < got.size(); ++i) {
      ASSERT_TRUE(same_point(got[i], test::brute_closest(s, &pts[3 * i], kInf))) << i;
      if (got[i].prim != kNoPrim) {
        ASSERT_LT(got[i].prim, n);
        ++found;
      }
    }
  }
  EXPECT_GT(found, 400u);
}

TEST(QueryClosestPoint, PointOnTriangleHasZeroDistanceAndLiesOnIt) {
  const test::Scene s = test::uniform_scene(500, 21);
  const Bvh bvh = build(s.view());
  for (std::size_t t = 0; t < 50; ++t) {
    const float* a = s.vertex(t, 0);
    ClosestPoint got;
    closest_points(bvh, s.view(), a, 1, kInf, &got);
    ASSERT_EQ(got.distance, 0.0f);
    ASSERT_EQ(got.point[0], a[0]);
    ASSERT_EQ(got.point[1], a[1]);
    ASSERT_EQ(got.point[2], a[2]);
  }
  // Barycentrics reproduce the point.
  const std::vector<float> pts = query_points(s, 200, 1);
  std::vector<ClosestPoint> got(pts.size() / 3);
  closest_points(bvh, s.view(), pts.data(), got.size(), kInf, got.data());
  for (const ClosestPoint& c : got) {
    if (c.prim == kNoPrim) continue;
    for (int k = 0; k < 3; ++k) {
      const double x = (1.0 - c.u - c.v) * s.vertex(c.prim, 0)[k] + double(c.u) * s.vertex(c.prim, 1)[k] +
                       double(c.v) * s.vertex(c.prim, 2)[k];
      ASSERT_NEAR(x, c.point[k], 1e-5);
    }
  }
}

// Far from the mesh the point still lies on its triangle and agrees with its barycentrics (it
// was p plus the offset, which at 1e17 against a unit triangle cancelled to x = 0).
TEST(QueryClosestPoint, FarQueriesGiveAPointOnTheTriangle) {
  const std::vector<float> v = {1, 2, 3, 2, 2, 3, 1, 3, 3};
  const TriangleMeshView mesh{v.data(), 3, nullptr, 0};
  const Bvh bvh = build(mesh);
  for (const float far : {1e17f, -3e20f, 1e30f}) {
    for (int axis = 0; axis < 3; ++axis) {
      float p[3] = {0, 0, 0};
      p[axis] = far;
      ClosestPoint c;
      closest_points(bvh, mesh, p, 1, kInf, &c);
      ASSERT_EQ(c.prim, 0u) << far << " " << axis;
      EXPECT_EQ(c.point[2], 3.0f) << far << " " << axis;  // the triangle's plane
      EXPECT_TRUE(c.point[0] >= 1.0f && c.point[0] <= 2.0f && c.point[1] >= 2.0f && c.point[1] <= 3.0f)
          << far << " " << axis << ": " << c.point[0] << " " << c.point[1];
      EXPECT_FLOAT_EQ(c.point[0], 1.0f + c.u);
      EXPECT_FLOAT_EQ(c.point[1], 2.0f + c.v);
    }
  }
}

TEST(QueryClosestPoint, ZeroAreaTrianglesUseTheirEdges) {
  // Each triangle repeats a vertex of the segment (0,0,0)-(1,0,0), in every position; the point
  // above the segment's middle is at distance 1 from all of them.
  const std::vector<float> v = {0, 0, 0, 1, 0, 0};
  const float p[3] = {0.5f, 0.0f, 1.0f};
  for (const auto& tri : {std::array<std::uint32_t, 3>{0, 0, 1}, {0, 1, 1}, {1, 0, 0}, {0, 1, 0}}) {
    const TriangleMeshView mesh{v.data(), 2, tri.data(), 1};
    const Bvh bvh = build(mesh);
    ClosestPoint got;
    closest_points(bvh, mesh, p, 1, kInf, &got);
    EXPECT_FLOAT_EQ(got.distance, 1.0f) << tri[0] << tri[1] << tri[2];
    EXPECT_FLOAT_EQ(got.point[0], 0.5f);
  }
}

TEST(QueryClosestPoint, NaNPointsAndEmptyTreesFindNothing) {
  const test::Scene s = test::uniform_scene(100, 2);
  const Bvh bvh = build(s.view());
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const float pts[] = {nan, 0, 0, 0, 0, nan, 0.1f, 0.2f, 0.3f};
  ClosestPoint got[3];
  closest_points(bvh, s.view(), pts, 3, kInf, got);
  EXPECT_EQ(got[0].prim, kNoPrim);
  EXPECT_EQ(got[0].distance, kInf);
  EXPECT_TRUE(std::isnan(got[0].point[0]));
  EXPECT_EQ(got[1].prim, kNoPrim);
  EXPECT_NE(got[2].prim, kNoPrim);
  const Bvh empty = build(test::uniform_scene(0, 1).view());
  const test::Scene none = test::uniform_scene(0, 1);
  closest_points(empty, none.view(), pts, 3, kInf, got);
  EXPECT_EQ(got[2].prim, kNoPrim);
}

TEST(QueryClosestPoint, WrongInputThrows) {
  const test::Scene s = test::uniform_scene(100, 2);
  const Bvh bvh = build(s.view());
  const float p[3] = {0, 0, 0};
  ClosestPoint got;
  EXPECT_THROW(closest_points(bvh, s.view(), p, 1, -1.0f, &got), InvalidInput);
  EXPECT_THROW(closest_points(bvh, s.view(), p, 1, std::numeric_limits<float>::quiet_NaN(), &got), InvalidInput);
  EXPECT_THROW(closest_points(bvh, test::uniform_scene(99, 2).view(), p, 1, kInf, &got), InvalidInput);
  EXPECT_THROW(closest_points(bvh, s.view(), nullptr, 1, kInf, &got), InvalidInput);
}

TEST(QueryClosestPoint, BoxTreesWithCallback) {
  std::size_t found = 0;
  for (const test::Scene& s : test::property_scenes(60, 31)) {
    SCOPED_TRACE(s.name);
    const Bvh bvh = build_boxes(test::boxes_of(s).view());
    const std::vector<float> pts = query_points(s, 20, 4);
    const std::size_t n = pts.size() / 3;
    std::vector<ClosestPoint> got(n);
    nearest_boxes(bvh, pts.data(), n, kInf, got.data(), [&](std::size_t i, std::uint32_t prim) {
      const query::PointOnTriangle q =
          query::closest_point_on_triangle(&pts[3 * i], s.vertex(prim, 0), s.vertex(prim, 1), s.vertex(prim, 2));
      return float(std::sqrt(q.d2));
    });
    for (std::size_t i = 0; i < n; ++i) {
      // Brute force with the callback's own rule (float distance, then index).
      float best = kInf;
      std::uint32_t prim = kNoPrim;
      if (query::usable_point(&pts[3 * i])) {
        for (std::size_t t = 0; t < s.triangle_count(); ++t) {
          if (!s.valid(t)) continue;
          const float d = float(std::sqrt(
              query::closest_point_on_triangle(&pts[3 * i], s.vertex(t, 0), s.vertex(t, 1), s.vertex(t, 2)).d2));
          if (d < best) best = d, prim = static_cast<std::uint32_t>(t);
        }
      }
      ASSERT_EQ(got[i].prim, prim) << i;
      ASSERT_EQ(got[i].distance, best) << i;
      found += prim != kNoPrim;
    }
  }
  EXPECT_GT(found, 500u);
}

TEST(QueryClosestPoint, CudaEqualsCpu) {
  if (!cuda_available()) GTEST_SKIP() << "no CUDA device: the GPU closest-point queries are not checked here";
  QueryOptions gpu;
  gpu.backend = Backend::cuda;
  std::size_t found = 0;
  for (const test::Scene& s : test::property_scenes(40, 6)) {
    SCOPED_TRACE(s.name);
    expect_points_match(build(s.view()), s, query_points(s, 100, 2), kInf, found, gpu);
    if (HasFatalFailure()) return;
  }
}

}  // namespace
}  // namespace hlbvh
