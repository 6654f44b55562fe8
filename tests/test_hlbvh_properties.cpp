// Property tests of the HLBVH build over hundreds of generated scenes: the output contract holds
// and closest-hit ray casting through the tree equals brute force.
#include <gtest/gtest.h>

#include <string>

#include "hlbvh/hlbvh.hpp"
#include "support/rays.hpp"
#include "support/scenes.hpp"

namespace hlbvh {
namespace {

struct Variant {
  const char* name;
  Options options;
};

std::vector<Variant> variants() {
  std::vector<Variant> v;
  v.push_back({"default", Options{}});
  Options o;
  o.max_leaf_size = 1;
  v.push_back({"leaf1", o});
  o = Options{};
  o.max_leaf_size = 16;
  o.cluster_bits = 0;
  v.push_back({"one-cluster-leaf16", o});
  o = Options{};
  o.morton_bits = 63;
  o.cluster_bits = 63;
  v.push_back({"63bit-every-code-a-cluster", o});
  o = Options{};
  o.cluster_bits = 6;
  o.sah_bins = 2;
  o.max_leaf_size = 3;
  v.push_back({"few-clusters-2bins", o});
  o = Options{};
  o.cluster_bits = 30;
  o.sah_bins = 64;
  o.traversal_cost = 3.0f;
  v.push_back({"every-code-a-cluster-64bins", o});
  v.push_back({"quality", preset_options(Preset::quality)});
  o = Options{};
  o.cluster_bits = 6;
  o.bottom_merge_size = 7;
  o.max_leaf_size = 2;
  v.push_back({"few-clusters-merge7-leaf2", o});
  v.push_back({"fast", preset_options(Preset::fast)});
  o = Options{};
  o.morton_bits = 30;
  o.cluster_bits = 9;
  o.size_bits = 3;
  v.push_back({"30bit-size3", o});
  return v;
}

TEST(HlbvhProperties, ValidOnEveryGeneratedScene) {
  int built = 0;
  for (const Variant& var : variants()) {
    for (const test::Scene& s : test::property_scenes(60, 1234)) {
      SCOPED_TRACE(std::string(var.name) + " / " + s.name);
      const Bvh bvh = build(s.view(), var.options);
      const ValidationResult r = validate(bvh, s.view());
      ASSERT_TRUE(r.ok) << r.message;
      ASSERT_EQ(bvh.stats.excluded, s.triangle_count() - s.valid_count());
      ASSERT_EQ(bvh.prim_order.size(), s.valid_count());
      ++built;
    }
  }
  EXPECT_EQ(built, 600);
}

TEST(HlbvhProperties, ClosestHitsMatchBruteForce) {
  test::RayComparison cmp;
  std::uint32_t seed = 7;
  for (const Variant& var : variants()) {
    for (const test::Scene& s : test::property_scenes(40, 99 + seed)) {
      test::compare_closest_hits(build(s.view(), var.options), s, 60, ++seed, cmp);
      ASSERT_EQ(cmp.mismatches, 0u) << var.name << ": " << cmp.first_mismatch;
    }
  }
  EXPECT_GT(cmp.hits, cmp.rays / 4) << "too few hits for the comparison to mean much";
}

TEST(HlbvhProperties, BoxesBuildValidTreesAndExcludeInvalidBoxes) {
  for (const test::Scene& s : test::property_scenes(80, 77)) {
    const test::BoxSet boxes = test::boxes_of(s, true, 5);
    SCOPED_TRACE(boxes.name);
    const Bvh bvh = build_boxes(boxes.view());
    const ValidationResult r = validate(bvh, boxes.view());
    ASSERT_TRUE(r.ok) << r.message;
    EXPECT_EQ(bvh.prim_order.size() + bvh.stats.excluded, boxes.count());
  }
}

TEST(HlbvhProperties, LargerScenesStayValid) {
  for (std::uint32_t seed : {1u, 2u}) {
    for (const test::Scene& s : {test::teapot_stadium_scene(60000, seed), test::clustered_scene(60000, seed),
                                 test::one_point_scene(20000, seed), test::sliver_scene(40000, seed)}) {
      SCOPED_TRACE(s.name);
      const Bvh bvh = build(s.view());
      const ValidationResult r = validate(bvh, s.view());
      ASSERT_TRUE(r.ok) << r.message;
    }
  }
}

}  // namespace
}  // namespace hlbvh
