// Ray queries: intersect() and occluded() equal a brute-force loop over every triangle with the
// same watertight test, on hundreds of generated scenes and both builders; watertightness on
// shared edges and vertices; the NaN rule; deep trees; errors; the CUDA path.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include "hlbvh/hlbvh.hpp"
#include "hlbvh/query.hpp"
#include "hlbvh/refit.hpp"
#include "support/query_brute.hpp"
#include "support/scenes.hpp"

namespace hlbvh {
namespace {

::testing::AssertionResult same_hit(const RayHit& got, const RayHit& want) {
  if (got.prim == want.prim && test::same_float(got.t, want.t) && test::same_float(got.u, want.u) &&
      test::same_float(got.v, want.v))
    return ::testing::AssertionSuccess();
  return ::testing::AssertionFailure() << "got (t " << got.t << ", prim " << got.prim << ", u " << got.u << ", v "
                                       << got.v << ") want (t " << want.t << ", prim " << want.prim << ", u " << want.u
                                       << ", v " << want.v << ")";
}

// Runs intersect and occluded over the rays and compares every answer with brute force.
void expect_rays_match(const Bvh& bvh, const test::Scene& s, const std::vector<Ray>& rays, std::size_t& hits,
                       const QueryOptions& options = {}) {
  std::vector<RayHit> got(rays.size());
  std::vector<std::uint8_t> occ(rays.size(), 7);
  std::vector<std::uint32_t> per_ray(rays.size(), 12345);
  QueryStats stats;
  stats.nodes_per_query = per_ray.data();
  intersect(bvh, s.view(), rays.data(), rays.size(), got.data(), &stats, options);
  occluded(bvh, s.view(), rays.data(), rays.size(), occ.data(), nullptr, options);
  std::uint64_t sum = 0;
  std::uint32_t max = 0;
  for (std::size_t i = 0; i < rays.size(); ++i) {
    const RayHit want = test::brute_hit(s, rays[i]);
    ASSERT_TRUE(same_hit(got[i], want)) << "ray " << i;
    ASSERT_EQ(occ[i], want.prim != kNoPrim ? 1 : 0) << "ray " << i;
    hits += want.prim != kNoPrim ? 1 : 0;
    sum += per_ray[i];
    max = std::max(max, per_ray[i]);
  }
  EXPECT_EQ(stats.queries, rays.size());
  EXPECT_EQ(stats.nodes_visited, sum);
  EXPECT_EQ(stats.max_nodes_visited, max);
}

TEST(QueryRays, MatchBruteForceOnPropertyScenes) {
  std::size_t rays = 0, hits = 0;
  std::uint32_t seed = 11;
  Options leaf1;
  leaf1.max_leaf_size = 1;
  for (const test::Scene& s : test::property_scenes(300, 2024)) {
    SCOPED_TRACE(s.name);
    const std::vector<Ray> r = test::query_rays(s, 60, ++seed);
    const Bvh trees[] = {build(s.view()), build_sweep(s.view()), build(s.view(), leaf1)};
    for (const Bvh& bvh : trees) {
      ASSERT_TRUE(validate(bvh, s.view()).ok);
      expect_rays_match(bvh, s, r, hits);
      if (HasFatalFailure()) return;
      rays += r.size();
    }
  }
  EXPECT_GT(hits, rays / 8) << "too few hits for the comparison to mean much";
}

// Every triangle duplicated: each hit is a tie in t, which the smaller index must win.
TEST(QueryRays, TiesGoToTheSmallestPrimitive) {
  test::Scene s = test::uniform_scene(400, 5);
  const std::size_t n = s.triangle_count();
  std::vector<float> copy(s.vertices);
  s.vertices.insert(s.vertices.begin(), copy.begin(), copy.end());  // copies first, then originals
  std::size_t hits = 0;
  const std::vector<Ray> rays = test::query_rays(s, 400, 77);
  // Builders order equal primitives by index; the third tree lists each leaf backwards, so the
  // larger index is met first and only the tie rule can pick the smaller.
  Bvh reversed = build(s.view());
  for (const Node& n : reversed.nodes) {
    if (is_leaf(n))
      std::reverse(reversed.prim_order.begin() + leaf_first(n),
                   reversed.prim_order.begin() + leaf_first(n) + leaf_count(n));
  }
  ASSERT_TRUE(validate(reversed, s.view()).ok);
  for (const Bvh& bvh : {build(s.view()), build_sweep(s.view()), reversed}) {
    std::vector<RayHit> got(rays.size());
    intersect(bvh, s.view(), rays.data(), rays.size(), got.data());
    for (std::size_t i = 0; i < rays.size(); ++i) {
      const RayHit want = test::brute_hit(s, rays[i]);
      ASSERT_TRUE(same_hit(got[i], want)) << "ray " << i;
      if (want.prim != kNoPrim) {
        ASSERT_LT(want.prim, n) << "the copy (smaller index) must win the tie";
        ++hits;
      }
    }
  }
  EXPECT_GT(hits, 100u);
}

// t_max exactly at the hit keeps it (closed interval); just below loses it.
TEST(QueryRays, IntervalIsClosed) {
  const test::Scene s = test::uniform_scene(300, 9);
  const Bvh bvh = build(s.view());
  std::size_t checked = 0;
  for (Ray r : test::query_rays(s, 300, 3)) {
    const RayHit h = test::brute_hit(s, r);
    if (h.prim == kNoPrim || !(h.t > r.t_min)) continue;
    r.t_max = h.t;
    RayHit got;
    intersect(bvh, s.view(), &r, 1, &got);
    ASSERT_EQ(got.prim, h.prim);
    r.t_min = h.t;
    intersect(bvh, s.view(), &r, 1, &got);
    ASSERT_EQ(got.prim, h.prim) << "t_min == t_max == the hit's t";
    r.t_min = 0.0f;
    r.t_max = std::nextafter(h.t, 0.0f);
    intersect(bvh, s.view(), &r, 1, &got);
    ASSERT_TRUE(same_hit(got, test::brute_hit(s, r)));
    ASSERT_FALSE(got.prim == h.prim && got.t == h.t);
    ++checked;
  }
  EXPECT_GT(checked, 50u);
}

TEST(QueryRays, NaNAndZeroRaysMiss) {
  const test::Scene s = test::uniform_scene(200, 1);
  const Bvh bvh = build(s.view());
  const float nan = std::numeric_limits<float>::quiet_NaN(), inf = std::numeric_limits<float>::infinity();
  std::vector<Ray> rays;
  // Aimed along z at the centroid of triangle 0.
  float c[3];
  for (int k = 0; k < 3; ++k) c[k] = (s.vertex(0, 0)[k] + s.vertex(0, 1)[k] + s.vertex(0, 2)[k]) / 3.0f;
  auto base = [&] { return Ray{{c[0], c[1], -5.0f}, {0.0f, 0.0f, 1.0f}}; };
  rays.push_back(base());  // a control ray through the scene: it must hit
  for (int k = 0; k < 3; ++k) {
    Ray r = base();
    r.origin[k] = nan;
    rays.push_back(r);
    r = base();
    r.dir[k] = nan;
    rays.push_back(r);
    r = base();
    r.origin[k] = inf;
    rays.push_back(r);
    r = base();
    r.dir[k] = -inf;
    rays.push_back(r);
  }
  Ray r = base();
  r.t_min = nan;
  rays.push_back(r);
  r = base();
  r.t_max = nan;
  rays.push_back(r);
  r = base();
  r.dir[2] = 0.0f;
  rays.push_back(r);
  r = base();
  r.dir[2] = 1e-40f;  // subnormal: the hit's t (5e40) overflows a float, which is a miss
  rays.push_back(r);
  std::vector<RayHit> got(rays.size());
  std::vector<std::uint8_t> occ(rays.size());
  intersect(bvh, s.view(), rays.data(), rays.size(), got.data());
  occluded(bvh, s.view(), rays.data(), rays.size(), occ.data());
  ASSERT_NE(got[0].prim, kNoPrim);
  EXPECT_EQ(occ[0], 1);
  for (std::size_t i = 1; i < rays.size(); ++i) {
    EXPECT_EQ(got[i].t, inf) << "ray " << i;
    EXPECT_EQ(got[i].prim, kNoPrim) << "ray " << i;
    EXPECT_EQ(occ[i], 0) << "ray " << i;
  }
}

// Rays through shared edges and vertices of a height field never slip through: vertical rays
// exactly through every interior vertex and through points on every interior edge, and oblique
// rays aimed at the same points.
TEST(QueryRays, WatertightOnSharedEdgesAndVertices) {
  const std::size_t nx = 24, ny = 17;
  const test::Scene s = test::grid_scene(nx, ny, 31);
  const Bvh bvh = build(s.view());
  std::vector<Ray> rays;
  std::mt19937 gen(4);
  std::uniform_real_distribution<float> off(-3.0f, 3.0f);
  auto aim = [&](float x, float z) {
    rays.push_back(Ray{{x, 5.0f, z}, {0.0f, -1.0f, 0.0f}});
    rays.push_back(Ray{{x, -5.0f, z}, {0.0f, 1.0f, 0.0f}});  // from below: double-sided
    const float o[3] = {x + off(gen), 4.0f, z + off(gen)};
    rays.push_back(Ray{{o[0], o[1], o[2]}, {x - o[0], 0.15f - o[1], z - o[2]}});
  };
  for (std::size_t j = 1; j < ny; ++j) {
    for (std::size_t i = 1; i < nx; ++i) {
      const float x = float(i), z = float(j);
      aim(x, z);  // a vertex shared by six triangles
      for (const float f : {0.125f, 0.5f, 0.875f}) {
        aim(x + f, z);                    // edge along x
        aim(x, z + f);                    // edge along z
        aim(x - 1.0f + f, z - 1.0f + f);  // the diagonal of the cell below-left
      }
    }
  }
  std::size_t hits = 0;
  expect_rays_match(bvh, s, rays, hits);
  // The vertical rays must hit; the oblique ones aim inside the grid's footprint by construction
  // only approximately, so they are checked against brute force above.
  for (std::size_t i = 0; i < rays.size(); ++i) {
    if (i % 3 == 2) continue;
    RayHit h;
    intersect(bvh, s.view(), &rays[i], 1, &h);
    ASSERT_NE(h.prim, kNoPrim) << "vertical ray " << i << " slipped through at x " << rays[i].origin[0] << " z "
                               << rays[i].origin[2];
  }
  EXPECT_GT(hits, rays.size() * 9 / 10);
}

// Flat, axis-aligned triangles make boxes of zero thickness, and rays aimed at their vertices
// and edges meet them where the slab distances round: the conservative box test must still open
// every leaf that brute force finds a hit in.
TEST(QueryRays, FlatTrianglesHitAtTheirEdges) {
  std::mt19937 gen(12);
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  std::size_t hits = 0;
  for (int scene = 0; scene < 12; ++scene) {
    test::Scene s = test::grid_scene(12, 9, 40 + scene);
    const float scale = std::pow(10.0f, float(scene % 6) - 3.0f) * 0.37f;
    for (std::size_t v = 0; v < s.vertices.size(); v += 3) {
      s.vertices[v] = s.vertices[v] * scale + 0.1f;
      s.vertices[v + 1] = 0.3f * scale;  // flat: every box is flat in y
      s.vertices[v + 2] = s.vertices[v + 2] * scale - 0.7f;
    }
    const Bvh bvh = build(s.view());
    std::vector<Ray> rays;
    for (std::size_t v = 0; v < s.vertices.size() / 3; ++v) {
      const float* p = &s.vertices[3 * v];
      for (int k = 0; k < 4; ++k) {
        const float o[3] = {p[0] + u(gen) * 5 * scale,
                            p[1] + (k % 2 ? 1.0f : -1.0f) * (0.01f + std::abs(u(gen))) * scale,
                            p[2] + u(gen) * 5 * scale};
        const float* q = k < 2 ? p : &s.vertices[3 * ((v + 1) % (s.vertices.size() / 3))];
        const float w = std::abs(u(gen));
        const float t[3] = {p[0] * w + q[0] * (1 - w), p[1], p[2] * w + q[2] * (1 - w)};  // on an edge or a vertex
        rays.push_back(Ray{{o[0], o[1], o[2]}, {t[0] - o[0], t[1] - o[1], t[2] - o[2]}});
      }
    }
    expect_rays_match(bvh, s, rays, hits);
    if (HasFatalFailure()) return;
  }
  EXPECT_GT(hits, 1000u);
}

// A caterpillar tree (every inner node has a leaf on the left) of 400 levels: paths deeper than
// the fixed stack run again with a deep one and still equal brute force.
TEST(QueryRays, DeepTreesBeyondTheFixedStack) {
  test::Scene s;
  const int n = 400;
  for (int i = 0; i < n; ++i) {
    const float x = float(i) * 0.01f;
    s.add({x, -1.0f, -1.0f}, {x, 1.0f, -1.0f}, {x, 0.0f, 1.0f});
  }
  Bvh bvh;
  bvh.max_leaf_size = 1;
  bvh.input_primitives = n;
  for (int i = 0; i < n; ++i) {
    const auto at = static_cast<std::uint32_t>(bvh.nodes.size());
    if (i + 1 < n) bvh.nodes.push_back(Node{{0, 0, 0}, {0, 0, 0}, at + 1, at + 2});
    bvh.nodes.push_back(Node{{0, 0, 0}, {0, 0, 0}, static_cast<std::uint32_t>(i), kLeafFlag | 1u});
    bvh.prim_order.push_back(static_cast<std::uint32_t>(n - 1 - i));  // deepest leaf = first triangle
  }
  refit(bvh, s.view());
  ASSERT_TRUE(validate(bvh, s.view()).ok) << validate(bvh, s.view()).message;
  ASSERT_GT(tree_shape(bvh).max_depth, 300u);
  std::vector<Ray> rays = test::query_rays(s, 200, 8);
  for (int i = 0; i < 50; ++i) rays.push_back(Ray{{-1.0f, 0.01f * i - 0.2f, 0.0f}, {1.0f, 0.0f, 0.0f}});
  for (int i = 0; i < 50; ++i) rays.push_back(Ray{{10.0f, 0.0f, 0.01f * i - 0.2f}, {-1.0f, 0.0f, 0.0f}});
  std::size_t hits = 0;
  expect_rays_match(bvh, s, rays, hits);
  EXPECT_GT(hits, 100u);
  if (cuda_available()) {  // the device reruns its overflowed rays on the host
    QueryOptions gpu;
    gpu.backend = Backend::cuda;
    expect_rays_match(bvh, s, rays, hits, gpu);
  }
  // The rays along the row visit a path of more than 128 levels.
  std::vector<std::uint32_t> per_ray(rays.size());
  QueryStats stats;
  stats.nodes_per_query = per_ray.data();
  std::vector<RayHit> got(rays.size());
  intersect(bvh, s.view(), rays.data(), rays.size(), got.data(), &stats);
  EXPECT_GT(stats.max_nodes_visited, 2 * 128u);
}

TEST(QueryRays, EmptyTreeGivesMisses) {
  const test::Scene s = test::nan_scene(5, 1);
  test::Scene all_nan = s;
  for (float& v : all_nan.vertices) v = std::numeric_limits<float>::quiet_NaN();
  const Bvh bvh = build(all_nan.view());
  ASSERT_TRUE(bvh.empty());
  const std::vector<Ray> rays = test::query_rays(s, 20, 2);
  std::vector<RayHit> got(rays.size(), RayHit{1, 2, 3, 4});
  std::vector<std::uint8_t> occ(rays.size(), 9);
  QueryStats stats;
  intersect(bvh, all_nan.view(), rays.data(), rays.size(), got.data(), &stats);
  occluded(bvh, all_nan.view(), rays.data(), rays.size(), occ.data());
  for (std::size_t i = 0; i < rays.size(); ++i) {
    EXPECT_EQ(got[i].prim, kNoPrim);
    EXPECT_EQ(got[i].t, std::numeric_limits<float>::infinity());
    EXPECT_EQ(occ[i], 0);
  }
  EXPECT_EQ(stats.queries, rays.size());
  EXPECT_EQ(stats.nodes_visited, 0u);
}

TEST(QueryRays, WrongInputThrows) {
  const test::Scene s = test::uniform_scene(50, 3);
  const Bvh bvh = build(s.view());
  const test::Scene other = test::uniform_scene(49, 3);
  Ray r{{0, 0, -5}, {0, 0, 1}};
  RayHit h;
  std::uint8_t o;
  EXPECT_THROW(intersect(bvh, other.view(), &r, 1, &h), InvalidInput);
  EXPECT_THROW(occluded(bvh, other.view(), &r, 1, &o), InvalidInput);
  EXPECT_THROW(intersect(bvh, s.view(), nullptr, 1, &h), InvalidInput);
  EXPECT_THROW(intersect(bvh, s.view(), &r, 1, nullptr), InvalidInput);
  EXPECT_NO_THROW(intersect(bvh, s.view(), nullptr, 0, nullptr));
  // An indexed mesh whose indices leave the vertex array: named when a ray meets the triangle.
  test::Scene idx = test::indexed_copy(s);
  const Bvh ibvh = build(idx.view());
  const std::vector<Ray> rays = test::query_rays(idx, 200, 5);  // many aimed at triangles
  for (std::uint32_t& i : idx.indices) i += 1000;
  std::vector<RayHit> got(rays.size());
  try {
    intersect(ibvh, idx.view(), rays.data(), rays.size(), got.data());
    ADD_FAILURE() << "no InvalidInput for indices out of range";
  } catch (const InvalidInput& e) {
    EXPECT_NE(std::string(e.what()).find("out of range"), std::string::npos) << e.what();
  }
  // Thread counts out of [0, kMaxThreads] (oneTBB's arena crashed on 70000) in every batch query.
  for (int threads : {-1, kMaxThreads + 1, 70000}) {
    QueryOptions bad_threads;
    bad_threads.threads = threads;
    EXPECT_THROW(intersect(bvh, s.view(), &r, 1, &h, nullptr, bad_threads), InvalidOption) << threads;
    EXPECT_THROW(occluded(bvh, s.view(), &r, 1, &o, nullptr, bad_threads), InvalidOption) << threads;
    const float p[3] = {0, 0, 0};
    ClosestPoint c;
    EXPECT_THROW(closest_points(bvh, s.view(), p, 1, 1.0f, &c, nullptr, bad_threads), InvalidOption) << threads;
    EXPECT_THROW((void)overlaps(bvh, s.view(), p, p, 1, bad_threads), InvalidOption) << threads;
  }
}

TEST(QueryRays, ThreadCountDoesNotChangeAnswers) {
  const test::Scene s = test::clustered_scene(3000, 4);
  const Bvh bvh = build(s.view());
  const std::vector<Ray> rays = test::query_rays(s, 5000, 6);
  std::vector<RayHit> a(rays.size()), b(rays.size());
  QueryOptions one;
  one.threads = 1;
  intersect(bvh, s.view(), rays.data(), rays.size(), a.data(), nullptr, one);
  intersect(bvh, s.view(), rays.data(), rays.size(), b.data());
  for (std::size_t i = 0; i < rays.size(); ++i) ASSERT_TRUE(same_hit(a[i], b[i])) << i;
}

// Box trees with a callback: the same traversal, the user's primitive test.
TEST(QueryRays, BoxTreesWithCallbackMatchBruteForce) {
  std::size_t hits = 0, total = 0;
  for (const test::Scene& s : test::property_scenes(60, 77)) {
    SCOPED_TRACE(s.name);
    const test::BoxSet boxes = test::boxes_of(s);
    const Bvh bvh = build_boxes(boxes.view());
    const std::vector<Ray> rays = test::query_rays(s, 30, 3);
    std::vector<RayHit> got(rays.size());
    std::vector<std::uint8_t> occ(rays.size());
    // The primitive: the triangle inside the box, tested by the library's own function.
    auto tri = [&](std::size_t i, std::uint32_t prim, float t_lo, float t_hi) -> float {
      query::TraceRay r;
      if (!query::usable_ray(rays[i], r)) return NAN;
      const query::RaySpace sp = query::make_ray_space(r.org, r.dir);
      query::TriangleHit h;
      if (!query::intersect_triangle(sp, s.vertex(prim, 0), s.vertex(prim, 1), s.vertex(prim, 2), t_lo, t_hi, h))
        return NAN;
      return h.t;
    };
    intersect_boxes(bvh, rays.data(), rays.size(), got.data(), tri);
    occluded_boxes(bvh, rays.data(), rays.size(), occ.data(), tri);
    for (std::size_t i = 0; i < rays.size(); ++i) {
      const RayHit want = test::brute_hit(s, rays[i]);
      ASSERT_EQ(got[i].prim, want.prim) << i;
      ASSERT_TRUE(test::same_float(got[i].t, want.t)) << i;
      ASSERT_EQ(occ[i], want.prim != kNoPrim ? 1 : 0) << i;
      hits += want.prim != kNoPrim;
      ++total;
    }
  }
  EXPECT_GT(hits, total / 8);
}

TEST(QueryRays, CudaEqualsCpu) {
  if (!cuda_available()) GTEST_SKIP() << "no CUDA device: the GPU ray queries are not checked here";
  QueryOptions gpu;
  gpu.backend = Backend::cuda;
  std::size_t hits = 0;
  for (const test::Scene& s : test::property_scenes(40, 5)) {
    SCOPED_TRACE(s.name);
    const Bvh bvh = build(s.view());
    expect_rays_match(bvh, s, test::query_rays(s, 100, 1), hits, gpu);
    if (HasFatalFailure()) return;
  }
}

TEST(QueryRays, CudaWithoutTheBackendIsAnOptionError) {
  if (cuda_available()) GTEST_SKIP() << "a CUDA device is present";
  const test::Scene s = test::uniform_scene(10, 1);
  const Bvh bvh = build(s.view());
  Ray r{{0, 0, -5}, {0, 0, 1}};
  RayHit h;
  QueryOptions gpu;
  gpu.backend = Backend::cuda;
  EXPECT_THROW(intersect(bvh, s.view(), &r, 1, &h, nullptr, gpu), InvalidOption);
  gpu.backend = Backend::automatic;  // falls back to the CPU
  EXPECT_NO_THROW(intersect(bvh, s.view(), &r, 1, &h, nullptr, gpu));
}

}  // namespace
}  // namespace hlbvh
