// The clustering of small top-level tasks: against its definition, and its SSE box arithmetic
// (the host's) against the plain-float one (a device's), on random cluster sets, byte for byte.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <numeric>
#include <random>
#include <utility>
#include <vector>

#include "core/refs.hpp"
#include "core/sah_bins.hpp"
#include "core/sweep_box.hpp"
#include "pipeline/top_block.hpp"
#include "pipeline/top_rotate.hpp"
#include "pipeline/top_small.hpp"
#include "support/reference_ploc.hpp"

namespace hlbvh {
namespace {

/// k clusters; cluster c is one leaf over weight[c] equal boxes, so TreeView::update can read it.
struct ClusterSet {
  std::vector<core::Aabb> box, sorted_boxes;
  std::vector<core::Vec3> centroid;
  std::vector<std::uint32_t> prims, leaf_count, external;
  std::vector<std::uint32_t> order;  // the task's permutation of the clusters on entry
};

ClusterSet random_clusters(std::uint32_t k, std::mt19937& rng) {
  ClusterSet s;
  std::uniform_real_distribution<float> coord(-50.0f, 50.0f), size(0.0f, 8.0f);
  std::uniform_int_distribution<int> kind(0, 5);
  for (std::uint32_t c = 0; c < k; ++c) {
    core::Aabb b;
    const int what = kind(rng);
    if (what == 0 && c > 0) {
      b = s.box[rng() % c];  // a duplicate: equal costs, ties decide
    } else {
      const core::Vec3 lo{coord(rng), coord(rng), coord(rng)};
      const float flat = what == 1 ? 0.0f : size(rng);  // flat boxes too
      b = {lo, {lo.x + size(rng), lo.y + flat, lo.z + size(rng)}};
    }
    s.box.push_back(b);
    s.centroid.push_back(core::centroid(b));
    const std::uint32_t w = 1 + rng() % 5;
    s.prims.push_back(w);
    s.external.push_back(core::leaf_ref(static_cast<std::uint32_t>(s.sorted_boxes.size())));
    s.leaf_count.resize(s.sorted_boxes.size() + w, 0u);
    s.leaf_count[s.sorted_boxes.size()] = w;
    s.sorted_boxes.insert(s.sorted_boxes.end(), w, b);
  }
  s.external.push_back(0u);  // the tree root's slot
  for (std::uint32_t c = 0; c < k; ++c) s.order.push_back(c);
  std::shuffle(s.order.begin(), s.order.end(), rng);
  return s;
}

constexpr core::AreaScale kScale{1.0f / 64.0f};

struct Result {
  std::vector<std::uint32_t> perm, children, external;
  std::vector<core::Aabb> node_box;
  std::vector<core::Subtree> node_sub;
  std::vector<pipeline::LeftChild> top_left;
};

/// A task's output before it is built: no nodes yet, the clusters as they arrive.
Result unbuilt(const ClusterSet& s) {
  const auto k = static_cast<std::uint32_t>(s.box.size());
  Result r;
  r.perm = s.order;
  r.children.assign(2 * k, 0u);
  r.external = s.external;
  r.node_box.assign(k, core::empty_box());
  r.node_sub.assign(k, core::Subtree{0.0f, 0u, 0u, 0u});
  r.top_left.assign(k, pipeline::LeftChild{0u, 0u});
  return r;
}

/// The task built by build_small_top; its nodes of at least `rotate_min_prims` primitives
/// rotated as they are made (the default: none, the clustering alone).
template <class Sweep>
Result run(const ClusterSet& s, std::uint32_t rotate_min_prims = ~0u) {
  const auto k = static_cast<std::uint32_t>(s.box.size());
  Result r = unbuilt(s);
  std::vector<std::uint32_t> leaf_count = s.leaf_count;
  const pipeline::TreeView tree{r.children.data(),  r.node_box.data(), r.node_sub.data(),
                                leaf_count.data(),  s.sorted_boxes.data(), r.top_left.data(),
                                /*top_base=*/0u,    core::CostModel{1.0f, 1.0f, 8u},
                                kScale,             /*merge_size=*/0u, rotate_min_prims};
  const pipeline::TopView v{tree, r.perm.data(), s.box.data(), s.centroid.data(), s.prims.data(),
                            r.external.data(), 16};
  pipeline::build_small_top<Sweep>(v, core::external_slot(k), 0u, k);
  return r;
}

template <class T>
bool same_bytes(const std::vector<T>& a, const std::vector<T>& b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(T)) == 0;
}

TEST(TopSmall, HostSimdSweepBuildsThePlainFloatTree) {
#if !HLBVH_SIMD_SWEEP
  GTEST_SKIP() << "this host compiler has no SSE: both sweeps are the plain one";
#else
  std::mt19937 rng(17);
  for (int trial = 0; trial < 400; ++trial) {
    const std::uint32_t k = 2 + rng() % (pipeline::kSmallTopTask - 1);
    const ClusterSet s = random_clusters(k, rng);
    // Every node rotated (top_rotate.hpp), which reads the same records in both forms.
    const Result want = run<core::ScalarSweep>(s, 0u);
    const Result got = run<core::SimdSweep>(s, 0u);
    ASSERT_TRUE(same_bytes(want.perm, got.perm)) << "trial " << trial << " k " << k;
    ASSERT_TRUE(same_bytes(want.children, got.children)) << "trial " << trial;
    ASSERT_TRUE(same_bytes(want.external, got.external)) << "trial " << trial;
    ASSERT_TRUE(same_bytes(want.node_box, got.node_box)) << "trial " << trial;
    ASSERT_TRUE(same_bytes(want.node_sub, got.node_sub)) << "trial " << trial;
    ASSERT_TRUE(same_bytes(want.top_left, got.top_left)) << "trial " << trial;
    // Each node's record of its left child is that child's (finalize places both children by it).
    for (std::uint32_t id = 0; id + 1 < k; ++id) {
      const std::uint32_t l = want.children[2 * id];
      const bool leaf = core::is_leaf_ref(l);
      EXPECT_EQ(want.top_left[id].size, leaf ? 1u : want.node_sub[l].size) << "trial " << trial << " node " << id;
      EXPECT_EQ(want.top_left[id].prims, leaf ? s.leaf_count[core::ref_index(l)] : want.node_sub[l].prims)
          << "trial " << trial << " node " << id;
    }
    // The root covers every cluster: the sweep did build a tree.
    const std::uint32_t root = want.external[k];
    ASSERT_FALSE(core::is_leaf_ref(root));
    EXPECT_EQ(want.node_sub[root].prims, [&] {
      std::uint32_t t = 0;
      for (std::uint32_t w : s.prims) t += w;
      return t;
    }());
  }
#endif
}

/// The reference clustering of the task (tests/support/reference_ploc.hpp) over the same items.
Result reference(const ClusterSet& s) {
  const auto k = static_cast<std::uint32_t>(s.box.size());
  Result want = unbuilt(s);
  std::vector<test::ClusterItem> items;
  for (std::uint32_t c : s.order) items.push_back({s.box[c], s.external[c]});
  want.external[k] = test::reference_ploc(items, pipeline::kTopMergeRadius, kScale, 0u, want.children, want.node_box);
  return want;
}

TEST(TopSmall, ClusteringBuildsTheTreeOfItsDefinition) {
  std::mt19937 rng(29);
  for (int trial = 0; trial < 400; ++trial) {
    const std::uint32_t k = 2 + rng() % (pipeline::kSmallTopTask - 1);
    const ClusterSet s = random_clusters(k, rng);
    const Result got = run<core::DefaultSweep>(s);
    const Result want = reference(s);
    ASSERT_EQ(want.children, got.children) << "trial " << trial << " k " << k;
    ASSERT_EQ(want.external, got.external) << "trial " << trial;
    ASSERT_TRUE(same_bytes(want.node_box, got.node_box)) << "trial " << trial;
  }
}

TEST(TopSmall, EqualBoxesEverywhereStillMergeEveryPass) {
  // Every distance ties: the lowest position wins, so the first two items of each run of
  // radius + 1 pair up, and the task must still end with one root over all k - 1 nodes.
  for (std::uint32_t k : {2u, 3u, 9u, 17u, pipeline::kSmallTopTask}) {
    std::mt19937 rng(k);
    ClusterSet s = random_clusters(k, rng);
    for (std::uint32_t c = 0; c < k; ++c) {
      s.box[c] = s.box[0];
      s.centroid[c] = s.centroid[0];
    }
    const Result got = run<core::DefaultSweep>(s);
    const Result want = reference(s);
    ASSERT_EQ(want.children, got.children) << "k " << k;
    const std::uint32_t root = got.external[k];
    ASSERT_FALSE(core::is_leaf_ref(root));
    ASSERT_EQ(root, k - 2) << "the root is the last node made";
    std::uint32_t prims = 0;
    for (std::uint32_t w : s.prims) prims += w;
    EXPECT_EQ(got.node_sub[root].prims, prims);
  }
}

// The host picks the AVX form of the nearest-neighbour pass where the CPU has it; both forms
// must give the same best distances and the same nearest items, ties included (duplicate
// boxes, and positions whose candidates tie across the two SSE vectors).
TEST(TopSmall, WidePassEqualsTheSsePassBitForBit) {
#if !HLBVH_AVX_CLUSTERING
  GTEST_SKIP() << "no AVX form of the pass on this host or compiler";
#else
  if (!core::cpu_has_avx()) GTEST_SKIP() << "this CPU has no AVX";
  using Items = pipeline::SmallTopItems<core::SimdSweep>;
  std::mt19937 rng(41);
  std::uniform_real_distribution<float> coord(-50.0f, 50.0f), size(0.0f, 8.0f);
  const core::AreaScale scale{1.0f / 64.0f};
  for (int trial = 0; trial < 400; ++trial) {
    const std::uint32_t n = 2 + static_cast<std::uint32_t>(rng() % (pipeline::kSmallTopTask - 1));
    Items sse, wide;
    for (std::uint32_t j = 0; j < n; ++j) {
      core::Aabb b;
      if (j > 0 && rng() % 4 == 0) {
        b = core::SimdSweep::aabb(sse.box[rng() % j]);  // a duplicate: equal distances
      } else {
        const core::Vec3 lo{coord(rng), coord(rng), coord(rng)};
        b = {lo, {lo.x + size(rng), lo.y + size(rng), lo.z + size(rng)}};
      }
      const core::SimdSweep::Box box = core::SimdSweep::load(b);
      sse.set(j, box, j, scale);
      wide.set(j, box, j, scale);
    }
    sse.close(n);
    wide.close(n);
    sse.find_nearest_sse(n, scale);
    wide.find_nearest(n, scale);  // the AVX form here
    for (std::uint32_t j = 0; j < n; ++j) {
      ASSERT_EQ(sse.nearest[j], wide.nearest[j]) << "trial " << trial << " item " << j << " of " << n;
      ASSERT_EQ(std::memcmp(&sse.best[j], &wide.best[j], sizeof(float)), 0) << "trial " << trial << " item " << j;
    }
  }
#endif
}

// The binning of a top task in AVX (one (-lo, hi) register a bin) against the SSE form's bins
// (the calls TopBlockBuilder::split makes without AVX): the same bins bit for bit, for every
// position and for a sample (strides as top_bin_stride gives them, and odd ones, from a first
// position past 0), duplicates and a flat axis included.
TEST(TopSmall, WideBinningEqualsTheSseBinsBitForBit) {
#if !HLBVH_AVX_CLUSTERING
  GTEST_SKIP() << "no AVX form of the binning on this host or compiler";
#else
  if (!core::cpu_has_avx()) GTEST_SKIP() << "this CPU has no AVX";
  using Sweep = core::SimdSweep;
  std::mt19937 rng(43);
  for (int trial = 0; trial < 200; ++trial) {
    const std::uint32_t k = 2 + static_cast<std::uint32_t>(rng() % (trial % 4 == 0 ? 30000 : 3000));
    ClusterSet s = random_clusters(k, rng);
    if (trial % 5 == 0)  // every centroid on one plane: a flat axis, every cluster in bin 0 there
      for (std::uint32_t c = 0; c < k; ++c) s.box[c].lo.y = s.box[c].hi.y = 2.5f;
    core::Aabb cb = core::empty_box();
    for (std::uint32_t c = 0; c < k; ++c) cb = core::merge(cb, core::centroid(s.box[c]));
    const int nb = 2 + static_cast<int>(rng() % 63);
    const core::BinFrame frame = core::make_bin_frame(cb, nb);
    std::vector<std::uint32_t> perm(k);
    std::iota(perm.begin(), perm.end(), 0u);
    std::shuffle(perm.begin(), perm.end(), rng);
    const std::uint32_t begin = trial % 3 == 0 ? static_cast<std::uint32_t>(rng() % k) : 0u;
    const std::uint32_t stride = trial % 2 == 0 ? pipeline::top_bin_stride(k - begin) : 1 + static_cast<std::uint32_t>(rng() % 7);
    std::vector<core::SweepBin<Sweep>> sse(3 * static_cast<std::size_t>(nb), core::SweepBin<Sweep>::empty());
    for (std::uint32_t p = begin; p < k; p += stride)
      core::bin_box(sse.data(), nb, frame, Sweep::load(s.box[perm[p]]), s.prims[perm[p]]);
    std::vector<core::Bin> got(3 * static_cast<std::size_t>(nb));
    pipeline::simd_clustering::bin_wide(perm.data(), s.box.data(), s.prims.data(), begin, k, stride, frame,
                                        got.data());
    for (int i = 0; i < 3 * nb; ++i) {
      const core::Bin want = sse[static_cast<std::size_t>(i)].bin();
      ASSERT_EQ(want.count, got[static_cast<std::size_t>(i)].count) << "trial " << trial << " bin " << i;
      ASSERT_EQ(std::memcmp(&want.box, &got[static_cast<std::size_t>(i)].box, sizeof(core::Aabb)), 0)
          << "trial " << trial << " bin " << i;
    }
  }
#endif
}

TEST(TopSmall, SimdHalfAreaAndNodeStoreEqualTheScalarOnesBitForBit) {
#if !HLBVH_SIMD_SWEEP
  GTEST_SKIP() << "this host compiler has no SSE";
#else
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> coord(-1e6f, 1e6f);
  for (int i = 0; i < 20000; ++i) {
    core::Aabb a{{coord(rng), coord(rng), coord(rng)}, {}}, b{{coord(rng), coord(rng), coord(rng)}, {}};
    a.hi = {a.lo.x + std::abs(coord(rng)), a.lo.y + std::abs(coord(rng)), a.lo.z};
    b.hi = {b.lo.x, b.lo.y + std::abs(coord(rng)), b.lo.z + std::abs(coord(rng))};
    const core::AreaScale s{1.0f / 3e6f};
    const core::Aabb m = core::ScalarSweep::merge(a, b);
    const auto ms = core::SimdSweep::merge(core::SimdSweep::load(a), core::SimdSweep::load(b));
    const core::Aabb back = core::SimdSweep::aabb(ms);
    ASSERT_EQ(std::memcmp(&m, &back, sizeof m), 0);
    const float x = core::ScalarSweep::area(m, s), y = core::SimdSweep::area(ms, s);
    ASSERT_EQ(std::memcmp(&x, &y, sizeof x), 0) << x << " vs " << y;
    // A node written from either form has the same 32 bytes, whatever was there before.
    Node from_scalar, from_simd;
    std::memset(&from_scalar, 0x5a, sizeof(Node));
    std::memset(&from_simd, 0xa5, sizeof(Node));
    const std::uint32_t ref_a = static_cast<std::uint32_t>(rng()), ref_b = static_cast<std::uint32_t>(rng());
    core::ScalarSweep::store_node(&from_scalar, m, ref_a, ref_b);
    core::SimdSweep::store_node(&from_simd, ms, ref_a, ref_b);
    ASSERT_EQ(std::memcmp(&from_scalar, &from_simd, sizeof(Node)), 0);
    ASSERT_EQ(from_simd.a, ref_a);
    ASSERT_EQ(from_simd.b, ref_b);
  }
#endif
}

TEST(TopSmall, BinIndicesOfTheThreeAxesEqualBinIndex) {
  // Lane-wise on the host; each must be bin_index's, inside the bounds, on them, past them, and
  // on a flat axis (inverse extent 0).
  std::mt19937 rng(11);
  std::uniform_real_distribution<float> coord(-4.0f, 4.0f);
  for (int i = 0; i < 200000; ++i) {
    const int bins = 2 + static_cast<int>(rng() % 63);
    core::Aabb cb{{coord(rng), coord(rng), coord(rng)}, {}};
    cb.hi = {cb.lo.x + std::abs(coord(rng)), i % 5 == 0 ? cb.lo.y : cb.lo.y + std::abs(coord(rng)), cb.lo.z + 1.0f};
    const core::BinFrame frame = core::make_bin_frame(cb, bins);
    const core::Vec3 c = i % 3 == 0 ? cb.hi : core::Vec3{coord(rng), coord(rng), coord(rng)};
    int got[3];
    core::bin_indices(frame, c, got);
    for (int a = 0; a < 3; ++a) ASSERT_EQ(got[a], core::bin_index(frame, c, a)) << "case " << i << " axis " << a;
  }
}

TEST(TopSmall, BinCutSidesEqualTheBinIndexComparison) {
  // The partition's test (core::BinCut) must send a centroid left exactly when its bin is at or
  // below the boundary: inside the bounds, on them, past them, on a flat axis, at every valid
  // boundary, NaN and infinities included.
  std::mt19937 rng(12);
  std::uniform_real_distribution<float> coord(-4.0f, 4.0f);
  const float odd[] = {NAN, INFINITY, -INFINITY, 0.0f, 1e-38f, -1e30f, 1e30f};
  for (int i = 0; i < 300000; ++i) {
    const int bins = 2 + static_cast<int>(rng() % 63);
    core::Aabb cb{{coord(rng), coord(rng), coord(rng)}, {}};
    cb.hi = {cb.lo.x + std::abs(coord(rng)), i % 5 == 0 ? cb.lo.y : cb.lo.y + std::abs(coord(rng)), cb.lo.z + 1.0f};
    const core::BinFrame frame = core::make_bin_frame(cb, bins);
    core::Vec3 c = i % 3 == 0 ? cb.hi : core::Vec3{coord(rng), coord(rng), coord(rng)};
    if (i % 7 == 0) c.x = c.y = c.z = odd[rng() % 7];
    const int axis = static_cast<int>(rng() % 3);
    const int bin = static_cast<int>(rng() % static_cast<unsigned>(bins - 1));  // 0 .. bins - 2
    ASSERT_EQ(core::make_bin_cut(frame, axis, bin).left(c), core::bin_index(frame, c, axis) <= bin)
        << "case " << i << " axis " << axis << " bin " << bin << " of " << bins;
  }
}

/// The same task built by plain recursion, both children after the node, and the node then
/// rotated: what TopBlockBuilder's loop over the larger child must equal.
void recursive_top(pipeline::TopBlockBuilder& b, const pipeline::TopView& v, std::uint32_t slot, std::uint32_t begin,
                   std::uint32_t end, const core::Aabb& cb) {
  if (end - begin == 1) {
    v.link(slot, v.external[v.perm[begin]]);
    return;
  }
  if (end - begin <= pipeline::kSmallTopTask) {
    pipeline::build_small_top(v, slot, begin, end);
    return;
  }
  const pipeline::TopSplit sp = b.split(begin, end, cb);
  const std::uint32_t id = v.node_id(sp.mid);
  v.link(slot, id);
  recursive_top(b, v, core::child_slot(id, 0), begin, sp.mid, sp.cb[0]);
  recursive_top(b, v, core::child_slot(id, 1), sp.mid, end, sp.cb[1]);
  v.tree.update(id, true);
  pipeline::rotate_top_node(v.tree, nullptr, id);
}

/// Random cluster sets, built with chains of 64 (the default) and of 1 to 3 nodes (so that
/// every call also recurses past its chain): the tree must be the plain recursion's, byte for
/// byte.
TEST(TopBlock, LoopOverTheLargerChildBuildsTheRecursiveTree) {
  std::mt19937 rng(41);
  for (int trial = 0; trial < 16; ++trial) {
    // Some tasks large enough to bin a sample (top_bin_stride) at their first nodes.
    const std::uint32_t k = 65u + static_cast<std::uint32_t>(rng() % (trial % 4 == 1 ? 30000 : 1000));
    const ClusterSet s = random_clusters(k, rng);
    const int chain = trial % 4 == 0 ? pipeline::TopBlockBuilder::kChain : 1 + trial % 3;
    auto build = [&](bool loop) {
      Result r = unbuilt(s);
      std::vector<std::uint32_t> leaf_count = s.leaf_count, tmp(k);
      // Every node rotated: the loop's order (deepest first along a chain) and the recursion's
      // must give the same rotations.
      const pipeline::TreeView tree{r.children.data(), r.node_box.data(), r.node_sub.data(), leaf_count.data(),
                                    s.sorted_boxes.data(), r.top_left.data(), 0u, core::CostModel{1.0f, 1.0f, 8u},
                                    kScale, 0u, 0u};
      const pipeline::TopView v{tree, r.perm.data(), s.box.data(), s.centroid.data(), s.prims.data(),
                                r.external.data(), 16};
      core::Aabb cb = core::empty_box();
      for (std::uint32_t c = 0; c < k; ++c) cb = core::merge(cb, core::Aabb{s.centroid[c], s.centroid[c]});
      pipeline::TopBlockBuilder b(v, tmp.data(), chain);
      if (loop)
        b.build(core::external_slot(k), 0u, k, cb);
      else
        recursive_top(b, v, core::external_slot(k), 0u, k, cb);
      return r;
    };
    const Result got = build(true);
    const Result want = build(false);
    ASSERT_TRUE(same_bytes(want.perm, got.perm)) << "trial " << trial << " k " << k << " chain " << chain;
    ASSERT_TRUE(same_bytes(want.children, got.children)) << "trial " << trial;
    ASSERT_TRUE(same_bytes(want.external, got.external)) << "trial " << trial;
    ASSERT_TRUE(same_bytes(want.node_box, got.node_box)) << "trial " << trial;
    ASSERT_TRUE(same_bytes(want.node_sub, got.node_sub)) << "trial " << trial;
    ASSERT_TRUE(same_bytes(want.top_left, got.top_left)) << "trial " << trial;
  }
}

/// Walks the tree below `root`: every cluster (a leaf reference) met once, each node's box
/// holding its children's, its record's primitive count their sum and its left child's record
/// that child's. Returns the clusters met.
std::uint32_t check_tree(const Result& r, const ClusterSet& s, std::uint32_t root) {
  std::vector<int> seen(s.box.size() + s.sorted_boxes.size(), 0);
  std::uint32_t clusters = 0;
  auto prims_of = [&](std::uint32_t ref) {
    return core::is_leaf_ref(ref) ? s.leaf_count[core::ref_index(ref)] : r.node_sub[ref].prims;
  };
  auto box_of = [&](std::uint32_t ref) {
    return core::is_leaf_ref(ref) ? s.sorted_boxes[core::ref_index(ref)] : r.node_box[ref];
  };
  std::vector<std::uint32_t> stack{root};
  while (!stack.empty()) {
    const std::uint32_t x = stack.back();
    stack.pop_back();
    if (core::is_leaf_ref(x)) {
      EXPECT_EQ(seen[core::ref_index(x)]++, 0) << "cluster met twice";
      ++clusters;
      continue;
    }
    const std::uint32_t l = r.children[2 * x], rt = r.children[2 * x + 1];
    EXPECT_EQ(r.node_sub[x].prims, prims_of(l) + prims_of(rt)) << "node " << x;
    EXPECT_EQ(r.top_left[x].prims, prims_of(l)) << "node " << x;
    for (std::uint32_t c : {l, rt}) {
      const core::Aabb b = box_of(c), p = r.node_box[x];
      EXPECT_TRUE(p.lo.x <= b.lo.x && p.lo.y <= b.lo.y && p.lo.z <= b.lo.z && b.hi.x <= p.hi.x &&
                  b.hi.y <= p.hi.y && b.hi.z <= p.hi.z)
          << "node " << x;
      stack.push_back(c);
    }
  }
  return clusters;
}

TEST(TopRotate, RotationsNeverRaiseTheCostAndKeepEveryCluster) {
  std::mt19937 rng(53);
  int rotated = 0;
  for (int trial = 0; trial < 300; ++trial) {
    const std::uint32_t k = 2 + rng() % (pipeline::kSmallTopTask - 1);
    const ClusterSet s = random_clusters(k, rng);
    const Result plain = run<core::DefaultSweep>(s);
    const Result turned = run<core::DefaultSweep>(s, 0u);
    const std::uint32_t root = turned.external[k];
    ASSERT_EQ(check_tree(turned, s, root), k) << "trial " << trial;
    ASSERT_EQ(root, plain.external[k]) << "a rotation keeps the node it is made at";
    const float before = plain.node_sub[root].cost, after = turned.node_sub[root].cost;
    EXPECT_LE(after, before * (1.0f + 1e-6f)) << "trial " << trial << " k " << k;
    rotated += turned.children != plain.children ? 1 : 0;
  }
  EXPECT_GT(rotated, 30) << "the trials should exercise rotations";
}

/// Node 0 over cluster A and node 1, node 1 over B and C: A and B lie together, C far away, so
/// C goes up to node 0 and A down into node 1.
TEST(TopRotate, AFarGrandchildMovesUpAndTheNearChildDown) {
  const core::Aabb a{{0, 0, 0}, {1, 1, 1}}, b{{1, 0, 0}, {2, 1, 1}}, c{{100, 0, 0}, {101, 1, 1}};
  std::vector<core::Aabb> sorted{a, b, c};
  std::vector<std::uint32_t> leaf_count{1, 1, 1};
  const std::uint32_t A = core::leaf_ref(0), B = core::leaf_ref(1), C = core::leaf_ref(2);
  for (std::uint32_t min_prims : {0u, 3u, 4u}) {
    std::vector<std::uint32_t> children{A, 1u, B, C};
    std::vector<core::Aabb> node_box(2);
    std::vector<core::Subtree> node_sub(2);
    std::vector<pipeline::LeftChild> top_left(2);
    std::vector<std::uint8_t> flags{pipeline::kLevelNode, pipeline::kSerialNode};
    const pipeline::TreeView tv{children.data(), node_box.data(), node_sub.data(), leaf_count.data(), sorted.data(),
                                top_left.data(), 0u, core::CostModel{1.0f, 1.0f, 8u}, kScale, 0u, min_prims};
    tv.update(1, true);
    tv.update(0, true);
    const float before = node_sub[0].cost;
    const bool turned = pipeline::rotate_top_node(tv, flags.data(), 0);
    if (min_prims > 3) {  // node 0 holds 3 primitives: below the threshold
      EXPECT_FALSE(turned);
      EXPECT_EQ(children, (std::vector<std::uint32_t>{A, 1u, B, C}));
      continue;
    }
    ASSERT_TRUE(turned);
    EXPECT_EQ(children, (std::vector<std::uint32_t>{C, 1u, B, A}));
    EXPECT_EQ(node_box[1].lo.x, 0.0f);
    EXPECT_EQ(node_box[1].hi.x, 2.0f);
    EXPECT_EQ(node_box[0].hi.x, 101.0f);
    EXPECT_LT(node_sub[0].cost, before);
    EXPECT_EQ(node_sub[0].size, 3u);
    EXPECT_EQ(top_left[0].prims, 1u);  // C
    EXPECT_EQ(flags[1], pipeline::kLevelNode) << "a node whose children change takes its parent's flag";
    EXPECT_FALSE(pipeline::rotate_top_node(tv, flags.data(), 0)) << "one pass leaves nothing to gain here";
  }
}

}  // namespace
}  // namespace hlbvh
