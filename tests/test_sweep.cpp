// The reference sweep-SAH builder: valid trees on every kind of scene, ray answers equal to brute
// force, clear errors on bad input, and a quality at least that of a median split.
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cstring>
#include <limits>
#include <string>
#include <vector>

#include "hlbvh/hlbvh.hpp"
#include "support/rays.hpp"
#include "support/scenes.hpp"

namespace hlbvh {
namespace {

using test::Scene;

std::size_t depth_of(const Bvh& bvh) { return tree_shape(bvh).max_depth; }

std::uint32_t largest_leaf(const Bvh& bvh) {
  std::uint32_t most = 0;
  for (const Node& n : bvh.nodes) {
    if (is_leaf(n)) most = std::max(most, leaf_count(n));
  }
  return most;
}

// A plain object-median tree: split each range in the middle of its centroids along the widest
// centroid axis. Emitted in preorder like the sweep builder; the yardstick's yardstick.
Bvh median_split_tree(const Scene& s, std::uint32_t max_leaf) {
  struct Prim {
    float lo[3], hi[3];
    std::uint32_t id;
    float c(int k) const { return lo[k] * 0.5f + hi[k] * 0.5f; }
  };
  std::vector<Prim> prims;
  for (std::uint32_t t = 0; t < s.triangle_count(); ++t) {
    if (!s.valid(t)) continue;
    Prim p{};
    p.id = t;
    for (int k = 0; k < 3; ++k) {
      p.lo[k] = std::min({s.vertex(t, 0)[k], s.vertex(t, 1)[k], s.vertex(t, 2)[k]});
      p.hi[k] = std::max({s.vertex(t, 0)[k], s.vertex(t, 1)[k], s.vertex(t, 2)[k]});
    }
    prims.push_back(p);
  }
  Bvh bvh;
  bvh.max_leaf_size = max_leaf;
  bvh.input_primitives = s.triangle_count();
  struct Task {
    std::uint32_t begin, end, parent;
  };
  std::vector<Task> stack{{0, std::uint32_t(prims.size()), 0xffffffffu}};
  while (!stack.empty() && !prims.empty()) {
    const Task task = stack.back();
    stack.pop_back();
    const auto index = std::uint32_t(bvh.nodes.size());
    if (task.parent != 0xffffffffu) bvh.nodes[task.parent].b = index;
    Node node{{prims[task.begin].lo[0], prims[task.begin].lo[1], prims[task.begin].lo[2]},
              {prims[task.begin].hi[0], prims[task.begin].hi[1], prims[task.begin].hi[2]}, 0, 0};
    float clo[3] = {std::numeric_limits<float>::max(), std::numeric_limits<float>::max(), std::numeric_limits<float>::max()};
    float chi[3] = {-clo[0], -clo[1], -clo[2]};
    for (std::uint32_t i = task.begin; i < task.end; ++i) {
      for (int k = 0; k < 3; ++k) {
        node.lo[k] = std::min(node.lo[k], prims[i].lo[k]);
        node.hi[k] = std::max(node.hi[k], prims[i].hi[k]);
        clo[k] = std::min(clo[k], prims[i].c(k));
        chi[k] = std::max(chi[k], prims[i].c(k));
      }
    }
    const std::uint32_t n = task.end - task.begin;
    if (n <= max_leaf) {
      node.a = task.begin;
      node.b = kLeafFlag | n;
      bvh.nodes.push_back(node);
      continue;
    }
    int axis = 0;
    for (int k = 1; k < 3; ++k) {
      if (chi[k] - clo[k] > chi[axis] - clo[axis]) axis = k;
    }
    const std::uint32_t mid = task.begin + n / 2;
    std::nth_element(prims.begin() + task.begin, prims.begin() + mid, prims.begin() + task.end,
                     [axis](const Prim& a, const Prim& b) { return a.c(axis) < b.c(axis); });
    node.a = index + 1;
    bvh.nodes.push_back(node);
    stack.push_back({mid, task.end, index});
    stack.push_back({task.begin, mid, 0xffffffffu});
  }
  for (const Prim& p : prims) bvh.prim_order.push_back(p.id);
  return bvh;
}

TEST(Sweep, PropertyScenesValidate) {
  int i = 0;
  for (const Scene& s : test::property_scenes(150, 2024)) {
    SCOPED_TRACE(s.name);
    Options o;
    o.max_leaf_size = 1 + (i++ % 8);
    const Bvh bvh = build_sweep(s.view(), o);
    const ValidationResult r = validate(bvh, s.view());
    ASSERT_TRUE(r.ok) << r.message;
    EXPECT_EQ(bvh.prim_order.size(), s.valid_count());
    EXPECT_EQ(bvh.stats.excluded, s.triangle_count() - s.valid_count());
    EXPECT_EQ(bvh.input_primitives, s.triangle_count());
    EXPECT_EQ(bvh.max_leaf_size, std::uint32_t(o.max_leaf_size));
    EXPECT_LE(largest_leaf(bvh), bvh.max_leaf_size);
  }
}

TEST(Sweep, BoxPropertyScenesValidate) {
  std::uint32_t seed = 0;
  for (const Scene& s : test::property_scenes(60, 77)) {
    const test::BoxSet boxes = test::boxes_of(s, /*invert=*/true, ++seed);
    SCOPED_TRACE(boxes.name);
    const Bvh bvh = build_sweep_boxes(boxes.view());
    const ValidationResult r = validate(bvh, boxes.view());
    ASSERT_TRUE(r.ok) << r.message;
    EXPECT_EQ(bvh.prim_order.size() + bvh.stats.excluded, boxes.count());
  }
}

TEST(Sweep, ClosestHitsMatchBruteForce) {
  test::RayComparison cmp;
  std::uint32_t seed = 100;
  for (const Scene& s : test::property_scenes(120, 31)) test::compare_closest_hits(build_sweep(s.view()), s, 150, ++seed, cmp);
  EXPECT_EQ(cmp.mismatches, 0u) << cmp.first_mismatch;
  EXPECT_GT(cmp.hits, cmp.rays / 4) << "too few hits for the comparison to mean much";
}

TEST(Sweep, IndexOutOfRangeThrowsNamingTheTriangle) {
  Scene s = test::grid_scene(5, 5, 3);
  s.indices[3 * 17 + 1] = 99;
  try {
    (void)build_sweep(s.view());
    FAIL() << "expected InvalidInput";
  } catch (const InvalidInput& e) {
    EXPECT_NE(std::string(e.what()).find("triangle 17: vertex index 99 out of range (mesh has 36 vertices)"),
              std::string::npos)
        << e.what();
  }
}

TEST(Sweep, SoupWithStrayVerticesThrows) {
  Scene s = test::uniform_scene(3, 1);
  s.vertices.resize(s.vertices.size() - 3);
  EXPECT_THROW((void)build_sweep(s.view()), InvalidInput);
}

TEST(Sweep, BadOptionsThrow) {
  const Scene s = test::uniform_scene(10, 1);
  Options o;
  o.max_leaf_size = 0;
  EXPECT_THROW((void)build_sweep(s.view(), o), InvalidOption);
  o = {};
  o.intersection_cost = -1;
  EXPECT_THROW((void)build_sweep(s.view(), o), InvalidOption);
}

TEST(Sweep, NanTrianglesExcludedAndCounted) {
  const Scene s = test::nan_scene(600, 5);
  const std::size_t invalid = s.triangle_count() - s.valid_count();
  ASSERT_GT(invalid, 0u);
  const Bvh bvh = build_sweep(s.view());
  EXPECT_EQ(bvh.stats.excluded, invalid);
  EXPECT_EQ(bvh.prim_order.size(), s.valid_count());
  for (std::uint32_t p : bvh.prim_order) EXPECT_TRUE(s.valid(p)) << p;
  EXPECT_TRUE(validate(bvh, s.view()).ok);
}

TEST(Sweep, EmptyInputGivesEmptyBvh) {
  const Bvh none = build_sweep(TriangleMeshView{});
  EXPECT_TRUE(none.empty());
  EXPECT_TRUE(none.prim_order.empty());
  EXPECT_EQ(none.input_primitives, 0u);

  Scene bad = test::uniform_scene(5, 1);
  for (float& v : bad.vertices) v = std::numeric_limits<float>::infinity();
  const Bvh all_bad = build_sweep(bad.view());
  EXPECT_TRUE(all_bad.empty());
  EXPECT_EQ(all_bad.stats.excluded, 5u);
  EXPECT_EQ(all_bad.input_primitives, 5u);
  EXPECT_TRUE(build_sweep_boxes(BoxesView{}).empty());
}

TEST(Sweep, OneTriangleIsOneLeaf) {
  const Scene s = test::uniform_scene(1, 8);
  const Bvh bvh = build_sweep(s.view());
  ASSERT_EQ(bvh.nodes.size(), 1u);
  EXPECT_TRUE(is_leaf(bvh.nodes[0]));
  EXPECT_EQ(leaf_first(bvh.nodes[0]), 0u);
  EXPECT_EQ(leaf_count(bvh.nodes[0]), 1u);
  EXPECT_EQ(bvh.prim_order, OutputVector<std::uint32_t>{0});
  for (int k = 0; k < 3; ++k) {
    EXPECT_EQ(bvh.nodes[0].lo[k], std::min({s.vertices[k], s.vertices[3 + k], s.vertices[6 + k]}));
    EXPECT_EQ(bvh.nodes[0].hi[k], std::max({s.vertices[k], s.vertices[3 + k], s.vertices[6 + k]}));
  }
}

TEST(Sweep, AllAtOnePointIsBalanced) {
  const Scene s = test::one_point_scene(5000, 3);
  const Bvh bvh = build_sweep(s.view());
  EXPECT_TRUE(validate(bvh, s.view()).ok);
  EXPECT_LE(depth_of(bvh), 12u);  // middle splits: ceil(log2(5000 / 8)) = 10
}

TEST(Sweep, ManyEqualTrianglesAreFastAndBalanced) {
  Scene s;
  for (int i = 0; i < 200000; ++i) s.add({0, 0, 0}, {1, 0, 0}, {0, 1, 0});
  const auto start = std::chrono::steady_clock::now();
  const Bvh bvh = build_sweep(s.view());
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  EXPECT_TRUE(validate(bvh, s.view()).ok);
  EXPECT_LE(depth_of(bvh), 16u);
  EXPECT_LT(seconds, 20.0);  // a chain would be quadratic: hours
}

TEST(Sweep, Deterministic) {
  const Scene s = test::clustered_scene(3000, 12);
  const Bvh a = build_sweep(s.view());
  const Bvh b = build_sweep(s.view());
  ASSERT_EQ(a.nodes.size(), b.nodes.size());
  EXPECT_EQ(std::memcmp(a.nodes.data(), b.nodes.data(), a.nodes.size() * sizeof(Node)), 0);
  EXPECT_EQ(a.prim_order, b.prim_order);
}

TEST(Sweep, HonoursMaxLeafSize) {
  const Scene s = test::uniform_scene(2000, 4);
  for (int leaf : {1, 2, 3, 8, 32, 1024}) {
    Options o;
    o.max_leaf_size = leaf;
    const Bvh bvh = build_sweep(s.view(), o);
    EXPECT_TRUE(validate(bvh, s.view()).ok) << leaf;
    EXPECT_LE(largest_leaf(bvh), std::uint32_t(leaf));
    if (leaf == 1) EXPECT_EQ(bvh.nodes.size(), 2 * s.triangle_count() - 1);
  }
}

TEST(Sweep, CostConstantsSteerLeaves) {
  const Scene s = test::uniform_scene(8, 6);
  Options o;
  o.traversal_cost = 1000;  // visiting a node costs more than testing all eight
  EXPECT_EQ(build_sweep(s.view(), o).nodes.size(), 1u);
  o.traversal_cost = 1e-3f;  // nodes nearly free: split the spread-out triangles
  EXPECT_GT(build_sweep(s.view(), o).nodes.size(), 1u);
}

TEST(Sweep, StatsAreFilled) {
  const Scene s = test::nan_scene(1000, 2);
  const Bvh bvh = build_sweep(s.view());
  const BuildStats& st = bvh.stats;
  EXPECT_EQ(st.builder, "sweep");
  EXPECT_EQ(st.backend, "cpu");
  EXPECT_EQ(st.input_primitives, 1000u);
  EXPECT_EQ(st.excluded, 1000u - s.valid_count());
  ASSERT_EQ(st.stages_ms.size(), 1u);
  EXPECT_EQ(st.stages_ms[0].first, "sweep");
  EXPECT_GE(st.build_ms, 0.0);
  EXPECT_EQ(st.build_ms, st.stages_ms[0].second);
  EXPECT_GE(st.peak_bytes, bvh.nodes.size() * sizeof(Node) + bvh.prim_order.size() * 4);
}

TEST(Sweep, TwoClustersGoToSeparateSubtrees) {
  Scene s;
  for (int i = 0; i < 300; ++i) {
    const float x = (i % 2 == 0 ? -100.0f : 100.0f) + float(i % 7) * 0.1f;
    s.add({x, 0, 0}, {x + 0.05f, 0.1f, 0}, {x, 0.1f, 0.05f});
  }
  const Bvh bvh = build_sweep(s.view());
  ASSERT_FALSE(is_leaf(bvh.nodes[0]));
  EXPECT_LT(bvh.nodes[1].hi[0], 0.0f);  // left subtree: the cluster at -100 (sorted first)
  EXPECT_GT(bvh.nodes[right_child(bvh.nodes[0])].lo[0], 0.0f);
}

TEST(Sweep, SahNoWorseThanMedianSplit) {
  for (const Scene& s : {test::uniform_scene(3000, 1), test::clustered_scene(3000, 2),
                         test::teapot_stadium_scene(3000, 3), test::sliver_scene(2000, 4), test::grid_scene(30, 30, 5)}) {
    const Bvh sweep = build_sweep(s.view());
    const Bvh median = median_split_tree(s, 8);
    ASSERT_TRUE(validate(median, s.view()).ok) << s.name << ": " << validate(median, s.view()).message;
    EXPECT_LE(sah_cost(sweep), sah_cost(median)) << s.name << ": sweep " << sah_cost(sweep) << ", median " << sah_cost(median);
  }
}

}  // namespace
}  // namespace hlbvh
