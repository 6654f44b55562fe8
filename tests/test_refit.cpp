// refit(): after random vertex motion the tree validates against the moved mesh and its queries
// equal brute force; topology is kept; boxes equal a fresh bottom-up computation; errors.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <cstring>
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

// Moves every finite vertex by up to `amount` of the scene's size (keeps NaN ones as they are, so
// the triangles excluded by the build stay invalid).
test::Scene moved(const test::Scene& s, float amount, std::uint32_t seed) {
  test::Scene m = s;
  std::mt19937 gen(seed);
  float scale = 0.0f;
  for (const float v : s.vertices) {
    if (std::isfinite(v)) scale = std::max(scale, std::abs(v));
  }
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  for (float& v : m.vertices) {
    if (std::isfinite(v)) v += amount * scale * u(gen);
  }
  return m;
}

// The same node bytes (memcmp wants non-null pointers even for 0 bytes: empty trees apart).
bool same_nodes(const OutputVector<Node>& a, const OutputVector<Node>& b) {
  return a.size() == b.size() && (a.empty() || std::memcmp(a.data(), b.data(), a.size() * sizeof(Node)) == 0);
}

// Boxes computed top-down recursively, the obvious way, to compare with the refit's.
void expect_boxes_are_tight(const Bvh& bvh, const test::Scene& s) {
  OutputVector<Node> want = bvh.nodes;
  for (std::size_t i = want.size(); i-- > 0;) {
    Node& n = want[i];
    float lo[3] = {INFINITY, INFINITY, INFINITY}, hi[3] = {-INFINITY, -INFINITY, -INFINITY};
    auto grow = [&](const float* plo, const float* phi) {
      for (int k = 0; k < 3; ++k) {
        lo[k] = std::min(lo[k], plo[k] + 0.0f);
        hi[k] = std::max(hi[k], phi[k] + 0.0f);
      }
    };
    if (is_leaf(n)) {
      for (std::uint32_t slot = leaf_first(n); slot < leaf_first(n) + leaf_count(n); ++slot) {
        for (int j = 0; j < 3; ++j) grow(s.vertex(bvh.prim_order[slot], j), s.vertex(bvh.prim_order[slot], j));
      }
    } else {
      grow(want[left_child(n)].lo, want[left_child(n)].hi);
      grow(want[right_child(n)].lo, want[right_child(n)].hi);
    }
    for (int k = 0; k < 3; ++k) {
      n.lo[k] = lo[k];
      n.hi[k] = hi[k];
    }
  }
  for (std::size_t i = 0; i < want.size(); ++i) {
    for (int k = 0; k < 3; ++k) {
      ASSERT_EQ(bvh.nodes[i].lo[k], want[i].lo[k]) << "node " << i;
      ASSERT_EQ(bvh.nodes[i].hi[k], want[i].hi[k]) << "node " << i;
    }
  }
}

TEST(Refit, MovedScenesValidateAndQueriesMatchBruteForce) {
  std::size_t hits = 0, rays_total = 0, moved_boxes = 0;
  std::uint32_t seed = 1;
  for (const test::Scene& s : test::property_scenes(200, 555)) {
    SCOPED_TRACE(s.name);
    Bvh bvh = build(s.view());
    const OutputVector<Node> before = bvh.nodes;
    const OutputVector<std::uint32_t> order = bvh.prim_order;
    const test::Scene m = moved(s, 0.2f, ++seed);
    refit(bvh, m.view());
    const ValidationResult v = validate(bvh, m.view());
    ASSERT_TRUE(v.ok) << v.message;
    ASSERT_EQ(bvh.prim_order, order);
    ASSERT_EQ(bvh.nodes.size(), before.size());
    for (std::size_t i = 0; i < before.size(); ++i) {
      ASSERT_EQ(bvh.nodes[i].a, before[i].a);
      ASSERT_EQ(bvh.nodes[i].b, before[i].b);
      moved_boxes += std::memcmp(&bvh.nodes[i], &before[i], 24) != 0;  // the six box floats
    }
    expect_boxes_are_tight(bvh, m);
    if (HasFatalFailure()) return;
    const std::vector<Ray> rays = test::query_rays(m, 30, seed);
    std::vector<RayHit> got(rays.size());
    intersect(bvh, m.view(), rays.data(), rays.size(), got.data());
    for (std::size_t i = 0; i < rays.size(); ++i) {
      const RayHit want = test::brute_hit(m, rays[i]);
      ASSERT_EQ(got[i].prim, want.prim) << "ray " << i;
      ASSERT_TRUE(test::same_float(got[i].t, want.t)) << "ray " << i;
      hits += want.prim != kNoPrim;
    }
    rays_total += rays.size();
  }
  EXPECT_GT(hits, rays_total / 8);
  EXPECT_GT(moved_boxes, 10000u) << "the motion must actually change boxes";
}

// Refit back to the original vertices gives the build's boxes bit for bit.
TEST(Refit, RefitToTheOriginalMeshRestoresTheBuild) {
  for (const test::Scene& s : test::property_scenes(60, 9)) {
    SCOPED_TRACE(s.name);
    const Bvh built = build(s.view());
    Bvh bvh = built;
    refit(bvh, moved(s, 0.5f, 3).view());
    refit(bvh, s.view());
    ASSERT_TRUE(same_nodes(bvh.nodes, built.nodes));
  }
}

TEST(Refit, LargeTreesUseEveryChunk) {
  // Large enough for many chunks and a deep top; thread counts must not change the boxes.
  const test::Scene s = test::uniform_scene(200000, 4);
  const Bvh built = build(s.view());
  const test::Scene m = moved(s, 0.05f, 8);
  Bvh a = built, b = built;
  QueryOptions one;
  one.threads = 1;
  refit(a, m.view(), one);
  refit(b, m.view());
  ASSERT_TRUE(validate(a, m.view()).ok);
  ASSERT_TRUE(same_nodes(a.nodes, b.nodes));
  expect_boxes_are_tight(a, m);
}

TEST(Refit, BoxTrees) {
  for (const test::Scene& s : test::property_scenes(60, 21)) {
    SCOPED_TRACE(s.name);
    const test::BoxSet boxes = test::boxes_of(s);
    Bvh bvh = build_boxes(boxes.view());
    const test::Scene m = moved(s, 0.3f, 2);
    test::BoxSet moved_boxes = test::boxes_of(m);
    refit_boxes(bvh, moved_boxes.view());
    const ValidationResult v = validate(bvh, moved_boxes.view());
    ASSERT_TRUE(v.ok) << v.message;
  }
}

TEST(Refit, WrongInputThrows) {
  const test::Scene s = test::uniform_scene(100, 6);
  Bvh bvh = build(s.view());
  const Bvh original = bvh;
  // Another triangle count: nothing changes.
  EXPECT_THROW(refit(bvh, test::uniform_scene(99, 6).view()), InvalidInput);
  EXPECT_THROW(refit(bvh, test::uniform_scene(101, 6).view()), InvalidInput);
  EXPECT_TRUE(same_nodes(bvh.nodes, original.nodes));
  // A NaN vertex in triangle 37: named.
  test::Scene bad = s;
  bad.vertices[9 * 37 + 4] = std::numeric_limits<float>::quiet_NaN();
  try {
    refit(bvh, bad.view());
    ADD_FAILURE() << "no InvalidInput for a NaN vertex";
  } catch (const InvalidInput& e) {
    EXPECT_NE(std::string(e.what()).find("triangle 37"), std::string::npos) << e.what();
  }
  // An index out of range: named.
  test::Scene idx = test::indexed_copy(s);
  Bvh ibvh = build(idx.view());
  idx.indices[3 * 12 + 1] = 1u << 30;
  try {
    refit(ibvh, idx.view());
    ADD_FAILURE() << "no InvalidInput for an index out of range";
  } catch (const InvalidInput& e) {
    EXPECT_NE(std::string(e.what()).find("triangle 12"), std::string::npos) << e.what();
  }
  // Boxes: wrong count, inverted box.
  test::BoxSet boxes = test::boxes_of(s);
  Bvh bbvh = build_boxes(boxes.view());
  EXPECT_THROW(refit_boxes(bbvh, test::boxes_of(test::uniform_scene(3, 1)).view()), InvalidInput);
  boxes.hi[3 * 5] = boxes.lo[3 * 5] - 1.0f;
  try {
    refit_boxes(bbvh, boxes.view());
    ADD_FAILURE() << "no InvalidInput for an inverted box";
  } catch (const InvalidInput& e) {
    EXPECT_NE(std::string(e.what()).find("box 5"), std::string::npos) << e.what();
  }
  // A NaN triangle the build excluded is no error: it is not in the tree.
  test::Scene nan = test::nan_scene(300, 4);
  Bvh nbvh = build(nan.view());
  ASSERT_GT(nbvh.stats.excluded, 0u);
  EXPECT_NO_THROW(refit(nbvh, nan.view()));
  // One that the new mesh makes valid is an error before anything changes: the tree cannot take
  // it in, and keeping it out would make every query miss it.
  test::Scene healed = nan;
  for (float& v : healed.vertices)
    if (!std::isfinite(v)) v = 0.5f;
  const OutputVector<Node> before = nbvh.nodes;
  try {
    refit(nbvh, healed.view());
    ADD_FAILURE() << "no InvalidInput for an excluded triangle made valid";
  } catch (const InvalidInput& e) {
    EXPECT_NE(std::string(e.what()).find("excluded by the build"), std::string::npos) << e.what();
  }
  EXPECT_TRUE(same_nodes(before, nbvh.nodes));
  // An empty tree stays empty.
  const test::Scene none = test::uniform_scene(0, 1);
  Bvh empty = build(none.view());
  EXPECT_NO_THROW(refit(empty, none.view()));
  EXPECT_TRUE(empty.empty());
  // A broken layout is reported, not followed.
  Bvh broken = build(s.view());
  broken.nodes[0].b = 0;
  EXPECT_THROW(refit(broken, s.view()), InvalidInput);
}

TEST(Refit, CudaEqualsCpu) {
  if (!cuda_available()) GTEST_SKIP() << "no CUDA device: the GPU refit is not checked here";
  QueryOptions gpu;
  gpu.backend = Backend::cuda;
  for (const test::Scene& s : test::property_scenes(60, 13)) {
    SCOPED_TRACE(s.name);
    Bvh a = build(s.view()), b = a;
    const test::Scene m = moved(s, 0.2f, 5);
    refit(a, m.view());
    refit(b, m.view(), gpu);
    ASSERT_TRUE(same_nodes(a.nodes, b.nodes));
  }
  const test::Scene s = test::uniform_scene(100, 6);
  Bvh bvh = build(s.view());
  test::Scene bad = s;
  bad.vertices[9 * 37 + 4] = std::numeric_limits<float>::quiet_NaN();
  EXPECT_THROW(refit(bvh, bad.view(), gpu), InvalidInput);
}

}  // namespace
}  // namespace hlbvh
