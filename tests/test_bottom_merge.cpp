// Bottom ranges built by merging (pipeline/bottom_merge.hpp): the tree of the clustering's
// definition, the primitives reordered so that every subtree is contiguous, and the host's SSE
// pass equal to the plain one.
#include <gtest/gtest.h>

#include <cstdint>
#include <algorithm>
#include <cstring>
#include <random>
#include <vector>

#include "hlbvh/hlbvh.hpp"
#include "hlbvh/mesh_io.hpp"
#include "pipeline/bottom_merge.hpp"
#include "support/reference_ploc.hpp"
#include "support/scenes.hpp"
#include "support/shipped_scene.hpp"

namespace hlbvh {
namespace {

constexpr core::AreaScale kScale{0.01f};

/// Random boxes in a 100-unit cube, some flat, some equal to their neighbour.
std::vector<core::Aabb> random_boxes(std::uint32_t n, std::mt19937& rng) {
  std::uniform_real_distribution<float> pos(0.0f, 100.0f), size(0.0f, 10.0f);
  std::vector<core::Aabb> boxes;
  for (std::uint32_t i = 0; i < n; ++i) {
    if (i > 0 && rng() % 8 == 0) {
      boxes.push_back(boxes.back());
      continue;
    }
    const core::Vec3 lo{pos(rng), pos(rng), pos(rng)};
    const float flat = rng() % 5 == 0 ? 0.0f : 1.0f;
    boxes.push_back({lo, {lo.x + size(rng), lo.y + size(rng) * flat, lo.z + size(rng)}});
  }
  return boxes;
}

struct Merged {
  pipeline::MergeTree tree;
  std::vector<std::uint32_t> ids;
  std::vector<core::Aabb> boxes;
};

/// Merges the whole range; `ids` start as 100 + position, so that a moved primitive is told by
/// its id.
template <class Sweep>
Merged merge(const std::vector<core::Aabb>& boxes) {
  Merged m;
  m.boxes = boxes;
  for (std::uint32_t i = 0; i < boxes.size(); ++i) m.ids.push_back(100 + i);
  pipeline::TreeView tv{};
  tv.scale = kScale;
  pipeline::merge_range<Sweep>(tv, m.ids.data(), m.boxes.data(), 0, static_cast<std::uint32_t>(boxes.size()),
                               m.tree);
  return m;
}

bool same_bytes(const void* a, const void* b, std::size_t n) { return std::memcmp(a, b, n) == 0; }

/// Checks that subtree `ref` covers positions [first, first + its size) and returns that size.
std::uint32_t check_contiguous(const pipeline::MergeTree& t, std::uint32_t ref, std::uint32_t first) {
  if (t.is_prim(ref)) {
    EXPECT_EQ(ref, first) << "a primitive must sit at its place in the left-to-right order";
    return 1;
  }
  const std::uint32_t k = ref - t.n;
  const std::uint32_t left = check_contiguous(t, t.child[0][k], first);
  EXPECT_EQ(t.mid[k], first + left);
  return left + check_contiguous(t, t.child[1][k], first + left);
}

TEST(BottomMerge, BuildsTheTreeOfTheClusteringsDefinition) {
  std::mt19937 rng(41);
  for (int trial = 0; trial < 300; ++trial) {
    const std::uint32_t n = 2 + rng() % (pipeline::kMaxBottomMerge - 1);
    const std::vector<core::Aabb> boxes = random_boxes(n, rng);
    const Merged got = merge<core::ScalarSweep>(boxes);
    // The reference over the input order: leaves are positions 0..n-1, node k is id n + k.
    std::vector<test::ClusterItem> items;
    for (std::uint32_t i = 0; i < n; ++i) items.push_back({boxes[i], i});
    std::vector<std::uint32_t> children(2 * (2 * n));
    std::vector<core::Aabb> made(n);
    const std::uint32_t root = test::reference_ploc(items, pipeline::BottomMergeItems<core::ScalarSweep>::kRadius,
                                                    kScale, n, children, made);
    ASSERT_EQ(root, n + (n - 2)) << "the last merge makes the root";
    ASSERT_EQ(got.tree.root(), root);
    for (std::uint32_t k = 0; k + 1 < n; ++k) {
      for (int side = 0; side < 2; ++side) {
        const std::uint32_t c = got.tree.child[side][k];
        // A primitive is named by its new position; its id tells where it came from.
        const std::uint32_t as_input = got.tree.is_prim(c) ? got.ids[c] - 100 : c;
        ASSERT_EQ(as_input, children[2 * (n + k) + side]) << "trial " << trial << " node " << k;
      }
    }
    // Every primitive moved with its box, exactly once.
    std::vector<int> seen(n, 0);
    for (std::uint32_t p = 0; p < n; ++p) {
      const std::uint32_t from = got.ids[p] - 100;
      ASSERT_LT(from, n);
      ++seen[from];
      ASSERT_TRUE(same_bytes(&got.boxes[p], &boxes[from], sizeof(core::Aabb)));
    }
    for (std::uint32_t i = 0; i < n; ++i) ASSERT_EQ(seen[i], 1);
    EXPECT_EQ(check_contiguous(got.tree, got.tree.root(), 0), n);
  }
}

TEST(BottomMerge, HostSsePassBuildsThePlainFloatTree) {
#if !HLBVH_SIMD_SWEEP
  GTEST_SKIP() << "this host compiler has no SSE: both passes are the plain one";
#else
  std::mt19937 rng(43);
  for (int trial = 0; trial < 400; ++trial) {
    const std::uint32_t n = 2 + rng() % (pipeline::kMaxBottomMerge - 1);
    const std::vector<core::Aabb> boxes = random_boxes(n, rng);
    const Merged want = merge<core::ScalarSweep>(boxes);
    const Merged got = merge<core::SimdSweep>(boxes);
    ASSERT_EQ(got.ids, want.ids) << "trial " << trial << " n " << n;
    for (std::uint32_t k = 0; k + 1 < n; ++k) {
      ASSERT_EQ(got.tree.child[0][k], want.tree.child[0][k]) << "trial " << trial << " node " << k;
      ASSERT_EQ(got.tree.child[1][k], want.tree.child[1][k]) << "trial " << trial << " node " << k;
      ASSERT_EQ(got.tree.mid[k], want.tree.mid[k]) << "trial " << trial << " node " << k;
    }
  }
#endif
}

TEST(BottomMerge, EqualBoxesStillEndInOneTree) {
  // Every distance ties: the lowest position wins, the closest pair is mutual, every pass merges.
  for (std::uint32_t n : {2u, 3u, 7u, pipeline::kMaxBottomMerge}) {
    const std::vector<core::Aabb> boxes(n, core::Aabb{{1, 2, 3}, {4, 5, 6}});
    const Merged got = merge<core::DefaultSweep>(boxes);
    EXPECT_EQ(check_contiguous(got.tree, got.tree.root(), 0), n);
  }
}

TEST(BottomMerge, LowersTheBunnysSahAndKeepsTheTreeValid) {
  const Mesh bunny = load_mesh(hlbvh::test::shipped_scene("bunny.ply"));
  Options merged;
  merged.bottom_merge_size = 32;
  const Bvh plain = build(bunny.view());
  const Bvh bvh = build(bunny.view(), merged);
  const ValidationResult v = validate(bvh, bunny.view());
  EXPECT_TRUE(v.ok) << v.message;
  EXPECT_LT(sah_cost(bvh), sah_cost(plain));
  // The same bytes on every thread count.
  merged.threads = 1;
  const Bvh one = build(bunny.view(), merged);
  ASSERT_EQ(one.nodes.size(), bvh.nodes.size());
  EXPECT_TRUE(same_bytes(one.nodes.data(), bvh.nodes.data(), bvh.nodes.size() * sizeof(Node)));
  EXPECT_TRUE(std::equal(one.prim_order.begin(), one.prim_order.end(), bvh.prim_order.begin()));
}

TEST(BottomMerge, MergeSizeOutOfRangeIsAnError) {
  const test::Scene s = test::uniform_scene(100, 1);
  for (int bad : {-1, 1, 33, 1000}) {
    Options o;
    o.bottom_merge_size = bad;
    EXPECT_THROW((void)build(s.view(), o), InvalidOption) << bad;
  }
}

}  // namespace
}  // namespace hlbvh
