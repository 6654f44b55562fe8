// Tree quality: the HLBVH's SAH cost stays near the full-sweep reference.
#include <gtest/gtest.h>

#include "hlbvh/hlbvh.hpp"
#include "hlbvh/mesh_io.hpp"
#include "support/scenes.hpp"
#include "support/shipped_scene.hpp"

namespace hlbvh {
namespace {

TEST(Quality, BunnySahWithinTwentyPercentOfSweep) {
  const Mesh bunny = load_mesh(hlbvh::test::shipped_scene("bunny.ply"));
  const double ours = sah_cost(build(bunny.view()));
  const double sweep = sah_cost(build_sweep(bunny.view()));
  EXPECT_LE(ours, 1.20 * sweep) << "hlbvh " << ours << " sweep " << sweep;
  EXPECT_GE(ours, 0.9 * sweep) << "a cost far below the sweep would mean sah_cost is miscounting";
}

TEST(Quality, SahCollapseBeatsFixedLeaves) {
  // The SAH leaf choice must never be worse than stopping at max_leaf_size primitives.
  const test::Scene s = test::clustered_scene(20000, 8);
  Options one;
  one.max_leaf_size = 1;
  const double leaf1 = sah_cost(build(s.view(), one));
  const double leaf8 = sah_cost(build(s.view()));
  EXPECT_LE(leaf8, leaf1);
}

}  // namespace
}  // namespace hlbvh
