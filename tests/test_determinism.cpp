// The same input and options give the same bytes, on any thread count, on every run, and
// whichever instruction set extensions the CPU lets the host loops use.
#include <gtest/gtest.h>

#include <cstring>

#include "core/cpu_features.hpp"
#include "hlbvh/hlbvh.hpp"
#include "hlbvh/mesh_io.hpp"
#include "support/scenes.hpp"
#include "support/shipped_scene.hpp"

namespace hlbvh {
namespace {

bool same_bytes(const Bvh& a, const Bvh& b) {
  return a.nodes.size() == b.nodes.size() && a.prim_order.size() == b.prim_order.size() &&
         std::memcmp(a.nodes.data(), b.nodes.data(), a.nodes.size() * sizeof(Node)) == 0 &&
         std::memcmp(a.prim_order.data(), b.prim_order.data(), a.prim_order.size() * 4) == 0;
}

void expect_deterministic(const TriangleMeshView& mesh, Options o, const std::string& what) {
  o.threads = 1;
  const Bvh reference = build(mesh, o);
  ASSERT_FALSE(reference.nodes.empty()) << what;
  for (int threads : {1, 2, 4}) {
    for (int run = 0; run < 3; ++run) {
      o.threads = threads;
      EXPECT_TRUE(same_bytes(reference, build(mesh, o))) << what << ": threads " << threads << " run " << run;
    }
  }
}

TEST(Determinism, BunnyIsByteIdenticalAcrossThreadCounts) {
  const Mesh bunny = load_mesh(hlbvh::test::shipped_scene("bunny.ply"));
  expect_deterministic(bunny.view(), Options{}, "bunny 30-bit");
  Options o;
  o.morton_bits = 63;
  o.cluster_bits = 21;
  expect_deterministic(bunny.view(), o, "bunny 63-bit");
  expect_deterministic(bunny.view(), preset_options(Preset::quality), "bunny quality preset (merged bottom ranges)");
}

TEST(Determinism, GeneratedScenesAreByteIdenticalAcrossThreadCounts) {
  for (const test::Scene& s : {test::teapot_stadium_scene(50000, 3), test::one_point_scene(30000, 4),
                               test::nan_scene(40000, 5), test::uniform_scene(80000, 6)}) {
    expect_deterministic(s.view(), Options{}, s.name);
  }
}

#if HLBVH_CPU_FEATURES
TEST(Determinism, TheBaselineCpuFormsBuildTheSameBytes) {
  // The loops chosen at run time (AVX clustering and binning, prepare's AVX loop, PDEP codes)
  // against the SSE2 forms every x86-64 runs, on whole builds of every preset.
  if (!core::cpu_has_avx() && !core::cpu_has_bmi2()) GTEST_SKIP() << "this CPU runs only the baseline forms";
  const Mesh bunny = load_mesh(hlbvh::test::shipped_scene("bunny.ply"));
  const test::Scene clumps = test::teapot_stadium_scene(50000, 3), soup = test::uniform_scene(80000, 6);
  struct Case {
    TriangleMeshView mesh;
    Options options;
    std::string what;
  };
  const Case cases[] = {{bunny.view(), Options{}, "bunny"},
                        {bunny.view(), preset_options(Preset::fast), "bunny fast preset (size classes)"},
                        {bunny.view(), preset_options(Preset::quality), "bunny quality preset"},
                        {clumps.view(), Options{}, clumps.name},
                        {soup.view(), Options{}, soup.name}};
  for (const Case& c : cases) {
    const Bvh wide = build(c.mesh, c.options);
    core::use_baseline_cpu_only(true);
    const Bvh baseline = build(c.mesh, c.options);
    core::use_baseline_cpu_only(false);
    ASSERT_FALSE(wide.nodes.empty()) << c.what;
    EXPECT_TRUE(same_bytes(wide, baseline)) << c.what;
  }
  EXPECT_TRUE(core::cpu_has_avx() || core::cpu_has_bmi2()) << "the switch must be off again";
}
#endif

}  // namespace
}  // namespace hlbvh
