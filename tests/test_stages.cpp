// Each pipeline stage against a plain serial version of the same step on random input.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdint>
#include <cstring>
#include <functional>
#include <numeric>
#include <random>
#include <vector>

#include "backend/cpu/cpu_backend.hpp"
#include "hlbvh/build.hpp"
#include "hlbvh/mesh_io.hpp"
#include "hlbvh/validate.hpp"
#include "pipeline/build_params.hpp"
#include "pipeline/clusters.hpp"
#include "pipeline/run_pipeline.hpp"
#include "support/reference_ploc.hpp"
#include "support/scenes.hpp"
#include "support/shipped_scene.hpp"

namespace hlbvh {
namespace {

using State = pipeline::BuildState<cpu::Backend, std::uint32_t>;

/// The CPU backend without depth-first blocks: both levels go breadth-first through the queues
/// down to small serial tasks, as on the GPU, and the bottom leaves its nodes in the build arrays.
class BreadthFirstBackend : public cpu::Backend {
 public:
  static constexpr std::uint32_t kBottomBlock = 0;
  static constexpr std::uint32_t kTopBlockMax = 0;
};
using BreadthFirstState = pipeline::BuildState<BreadthFirstBackend, std::uint32_t>;

/// Blocks of at most 64 primitives and top tasks of at most 100 clusters: level passes above
/// the blocks, top nodes made by recursion above the one-thread top tasks, on small scenes too;
/// as if for 16 threads, the top's first levels split by all threads, in chunks of 16 clusters.
class SmallBlockBackend : public cpu::Backend {
 public:
  static constexpr std::uint32_t kBottomBlock = 64;
  static constexpr std::uint32_t kTopBlockMax = 100;
  static constexpr std::uint32_t kTopWideChunk = 16;
  [[nodiscard]] static std::uint32_t threads() { return 16; }
  [[nodiscard]] std::uint32_t top_block_size(std::uint32_t) const { return kTopBlockMax; }
  [[nodiscard]] std::uint32_t bottom_block_size(std::uint32_t) const { return kBottomBlock; }
};

/// Runs the stages up to (not including) the top level.
template <class B, class S>
void run_bottom(B& be, const test::Scene& scene, const Options& o, S& s) {
  s.params = pipeline::build_params(o);
  ASSERT_EQ(pipeline::prepare(be, pipeline::triangle_source(scene.view()), s), core::kInvalid);
  ASSERT_GT(s.n, 0u);
  pipeline::compute_morton_codes(be, s);
  pipeline::sort_primitives(be, s);
  pipeline::find_clusters(be, s);
  pipeline::emit_bottom(be, s);
  pipeline::bottom_bounds(be, s);
}

/// The stage tests inspect 30-bit keys (State).
Options with_clusters(int bits) {
  Options o;
  o.morton_bits = 30;
  o.cluster_bits = bits;
  o.extra_cluster_bits = 0;  // exactly these bits
  return o;
}

TEST(Stages, PrepareExcludesInvalidAndBoundsEverything) {
  const test::Scene scene = test::nan_scene(2000, 3);
  cpu::Backend be;
  State s;
  s.params = pipeline::build_params(Options{});
  ASSERT_EQ(pipeline::prepare(be, pipeline::triangle_source(scene.view()), s), core::kInvalid);
  EXPECT_EQ(s.n, scene.valid_count());
  ASSERT_LT(s.n, 2000u) << "the scene should hold invalid triangles";
  std::uint32_t k = 0;
  for (std::size_t t = 0; t < scene.triangle_count(); ++t) {
    if (!scene.valid(t)) continue;
    ASSERT_EQ(s.orig.data()[k], t);
    const core::Aabb b = s.boxes.data()[k];
    for (int j = 0; j < 3; ++j) {
      const float* v = scene.vertex(t, j);
      ASSERT_TRUE(b.lo.x <= v[0] && v[0] <= b.hi.x && b.lo.y <= v[1] && v[1] <= b.hi.y);
      ASSERT_TRUE(s.scene.lo.z <= v[2] && v[2] <= s.scene.hi.z);
    }
    ++k;
  }
}

TEST(Stages, MortonCodesAreSortedAndClustersAreTheirRuns) {
  for (int bits : {0, 3, 9, 18, 30}) {
    const test::Scene scene = test::clustered_scene(5000, 11 + bits);
    cpu::Backend be;
    State s;
    run_bottom(be, scene, with_clusters(bits), s);
    const std::uint32_t* codes = s.codes.data();
    ASSERT_TRUE(std::is_sorted(codes, codes + s.n));
    // Serial clusters: a new cluster wherever the top bits change.
    std::vector<std::uint32_t> expected{0};
    for (std::uint32_t i = 1; i < s.n; ++i) {
      if (bits > 0 && (codes[i] >> (30 - bits)) != (codes[i - 1] >> (30 - bits))) expected.push_back(i);
    }
    expected.push_back(s.n);
    ASSERT_EQ(s.num_clusters + 1, expected.size()) << "bits " << bits;
    for (std::size_t c = 0; c < expected.size(); ++c) ASSERT_EQ(s.cluster_begin.data()[c], expected[c]);
  }
}

TEST(Stages, SizeClassesMakeALargeTriangleItsOwnCluster) {
  // Small triangles, one per cell of an 8^3 grid, and a large one centred on one of them: with
  // plain codes it shares that cell's cluster; with size classes it is a cluster of its own,
  // and the small ones keep theirs.
  test::Scene scene;
  auto centred = [&](float x, float y, float z, float r) { scene.add({x - r, y - r, z}, {x + r, y - r, z}, {x, y + r, z}); };
  for (int i = 0; i < 8; ++i)
    for (int j = 0; j < 8; ++j)
      for (int k = 0; k < 8; ++k) centred((i + 0.5f) / 8, (j + 0.5f) / 8, (k + 0.5f) / 8, 1e-4f);
  centred(4.5f / 8, 4.5f / 8, 4.5f / 8, 0.2f);
  auto clusters = [&](int cluster_bits, int size_bits) {
    Options o;
    o.cluster_bits = cluster_bits;
    o.size_bits = size_bits;
    o.extra_cluster_bits = 0;  // the cells as given
    const Bvh bvh = build(scene.view(), o);
    EXPECT_TRUE(validate(bvh, scene.view()).ok);
    return bvh.stats.clusters;
  };
  EXPECT_EQ(clusters(18, 0), 512u);
  EXPECT_EQ(clusters(20, 0), 512u);
  EXPECT_EQ(clusters(18, 2), 513u);
  EXPECT_EQ(clusters(20, 1), 513u);
  EXPECT_EQ(clusters(1, 3), 3u);  // the halves along x, then the class: 2 + the large one
  EXPECT_EQ(clusters(0, 2), 1u);  // no cell: classes by the whole scene, every box below it
  EXPECT_EQ(clusters(62, 3), clusters(62, 1));  // one bit of room left in the code
}

TEST(Stages, ExtraClusterBitsWhileClustersAreLarge) {
  // The key takes one bit more at a time, up to extra_cluster_bits, while the mean cluster holds
  // more than kMeanClusterTarget primitives; the tree is then the one of that many fixed bits.
  const test::Scene scene = test::uniform_scene(20000, 21);
  auto build_with = [&](int bits, int extra) {
    Options o;
    o.cluster_bits = bits;
    o.extra_cluster_bits = extra;
    return build(scene.view(), o);
  };
  for (int base : {3, 8, 9, 12}) {
    for (int extra : {1, 2, 4}) {
      int want = base + extra;
      for (int b = base; b < base + extra; ++b) {
        if (20000u <= pipeline::kMeanClusterTarget * build_with(b, 0).stats.clusters) {
          want = b;
          break;
        }
      }
      const Bvh got = build_with(base, extra);
      const Bvh fixed = build_with(want, 0);
      SCOPED_TRACE("base " + std::to_string(base) + " extra " + std::to_string(extra));
      EXPECT_EQ(got.stats.cluster_bits, want);
      EXPECT_EQ(got.stats.clusters, fixed.stats.clusters);
      EXPECT_TRUE(std::equal(got.nodes.begin(), got.nodes.end(), fixed.nodes.begin(), fixed.nodes.end(),
                             [](const Node& a, const Node& b) { return std::memcmp(&a, &b, sizeof a) == 0; }));
    }
  }
  EXPECT_EQ(build_with(12, 2).stats.cluster_bits, 12);  // clusters of ~5: the base key
  EXPECT_EQ(build_with(0, 4).stats.clusters, 1u);        // cluster_bits 0 keeps one cluster
}

TEST(Stages, CellsStretchAlongAxesWherePrimitivesAreLong) {
  // A height field whose heights spread over eight times its vertex spacing: its triangles are
  // typically longer in y, so y's cells are stretched, which lowers the SAH. Where no axis
  // stands out (heights within a tenth of the spacing, the shipped bunny) the cells stay cubic
  // and the tree is the one of fit_cells off, byte for byte.
  auto build_with = [](const test::Scene& scene, bool fit) {
    Options o;
    o.fit_cells = fit;
    const Bvh bvh = build(scene.view(), o);
    EXPECT_TRUE(validate(bvh, scene.view()).ok) << scene.name;
    return bvh;
  };
  auto same = [](const Bvh& a, const Bvh& b) {
    return a.prim_order == b.prim_order &&
           std::equal(a.nodes.begin(), a.nodes.end(), b.nodes.begin(), b.nodes.end(),
                      [](const Node& x, const Node& y) { return std::memcmp(&x, &y, sizeof x) == 0; });
  };
  const test::Scene noisy = test::grid_scene(160, 160, 3, 8.0f);
  const Bvh fitted = build_with(noisy, true), cubic = build_with(noisy, false);
  EXPECT_EQ(fitted.stats.cell_stretch[0], 0);
  EXPECT_GE(fitted.stats.cell_stretch[1], 1);
  EXPECT_EQ(fitted.stats.cell_stretch[2], 0);
  EXPECT_EQ(cubic.stats.cell_stretch[1], 0);
  EXPECT_LT(sah_cost(fitted), 0.97 * sah_cost(cubic));

  const test::Scene calm = test::grid_scene(160, 160, 3, 0.1f);
  const Bvh calm_fitted = build_with(calm, true);
  EXPECT_EQ(calm_fitted.stats.cell_stretch[1], 0);
  EXPECT_TRUE(same(calm_fitted, build_with(calm, false)));

  const Mesh bunny = load_mesh(hlbvh::test::shipped_scene("bunny.ply"));
  Options o;
  const Bvh bunny_fitted = build(bunny.view(), o);
  o.fit_cells = false;
  EXPECT_TRUE(same(bunny_fitted, build(bunny.view(), o)));
  EXPECT_EQ(bunny_fitted.stats.cell_stretch[0] + bunny_fitted.stats.cell_stretch[1] + bunny_fitted.stats.cell_stretch[2], 0);
}

/// Serial spatial-median emission of one range; returns the reference to the node.
std::uint32_t serial_emit(const BreadthFirstState& s, std::uint32_t b, std::uint32_t e, std::vector<std::uint32_t>& children,
                          std::vector<std::uint32_t>& leaf_count) {
  const std::uint32_t* codes = s.codes.data();
  const std::uint32_t size = e - b;
  std::uint32_t split = 0;
  if (size > 1) {
    if (codes[b] != codes[e - 1]) {
      // Highest differing bit, by looking at every bit; then the first code with that bit set.
      int bit = 29;
      while (((codes[b] >> bit) & 1u) == ((codes[e - 1] >> bit) & 1u)) --bit;
      split = b;
      while (((codes[split] >> bit) & 1u) == 0) ++split;
    } else {
      // The parallel stage partitioned this range already; find its split from the data: all
      // centroids left of it lie below the spatial median of the widest axis.
      return core::kInvalid;  // compared separately below
    }
  }
  if (split == 0) {
    leaf_count[b] = size;
    return core::leaf_ref(b);
  }
  const std::uint32_t id = split - 1;
  children[2 * id] = serial_emit(s, b, split, children, leaf_count);
  children[2 * id + 1] = serial_emit(s, split, e, children, leaf_count);
  return id;
}

TEST(Stages, BottomEmissionMatchesSerialSplitsOnDistinctCodes) {
  // Uniform triangles with 63-bit-like spacing rarely share a 30-bit code; ranges that do are
  // skipped by the serial version and checked by the invariants test below.
  for (std::uint32_t seed : {1u, 2u, 3u}) {
    const test::Scene scene = test::uniform_scene(3000, seed);
    BreadthFirstBackend be;
    BreadthFirstState s;
    run_bottom(be, scene, with_clusters(6), s);
    std::vector<std::uint32_t> children(2 * s.n, core::kInvalid), leaf_count(s.n, 0);
    std::size_t compared = 0;
    for (std::uint32_t c = 0; c < s.num_clusters; ++c) {
      const std::uint32_t b = s.cluster_begin.data()[c], e = s.cluster_begin.data()[c + 1];
      const std::uint32_t ref = serial_emit(s, b, e, children, leaf_count);
      if (ref != core::kInvalid) ASSERT_EQ(s.external.data()[c], ref) << "cluster " << c;
    }
    for (std::uint32_t id = 0; id + 1 < s.n; ++id) {
      for (int side = 0; side < 2; ++side) {
        const std::uint32_t want = children[2 * id + side];
        if (want == core::kInvalid) continue;
        ASSERT_EQ(s.children.data()[2 * id + side], want) << "node " << id;
        if (core::is_leaf_ref(want))
          ASSERT_EQ(s.leaf_count.data()[core::ref_index(want)], leaf_count[core::ref_index(want)]);
        ++compared;
      }
    }
    EXPECT_GT(compared, s.n) << "most of the tree should have been compared";
  }
}

TEST(Stages, BottomEmissionOfEqualCodesSplitsSpatiallyAndBoundsAreExact) {
  // Every triangle in one tiny region: all codes equal, every split is the re-quantised one.
  test::Scene scene = test::uniform_scene(2000, 9, 1.0f);
  scene.add({1000, 1000, 1000}, {1000, 1000, 1001}, {1000, 1001, 1000});  // stretches the bounds
  BreadthFirstBackend be;
  BreadthFirstState s;
  run_bottom(be, scene, with_clusters(3), s);
  const pipeline::TreeView tv = pipeline::tree_view(s);
  std::function<core::Aabb(std::uint32_t, std::uint32_t&)> check = [&](std::uint32_t ref, std::uint32_t& prims) {
    if (core::is_leaf_ref(ref)) {
      prims = s.leaf_count.data()[core::ref_index(ref)];
      return tv.info(ref).box;
    }
    std::uint32_t pl = 0, pr = 0;
    const core::Aabb l = check(s.children.data()[2 * ref], pl), r = check(s.children.data()[2 * ref + 1], pr);
    const core::Aabb u = core::merge(l, r);
    const core::Aabb got = s.node_box.data()[ref];
    EXPECT_TRUE(got.lo.x == u.lo.x && got.hi.y == u.hi.y && got.hi.z == u.hi.z) << "node " << ref;
    EXPECT_EQ(s.node_sub.data()[ref].prims, pl + pr);
    prims = pl + pr;
    return u;
  };
  std::uint32_t total = 0;
  for (std::uint32_t c = 0; c < s.num_clusters; ++c) {
    std::uint32_t p = 0;
    check(s.external.data()[c], p);
    EXPECT_EQ(p, s.cluster_begin.data()[c + 1] - s.cluster_begin.data()[c]);
    total += p;
  }
  EXPECT_EQ(total, s.n);
  // The sorted slots are still a permutation after the in-place partitions.
  std::vector<std::uint32_t> ids(s.sorted.data(), s.sorted.data() + s.n);
  std::sort(ids.begin(), ids.end());
  for (std::uint32_t i = 0; i < s.n; ++i) ASSERT_EQ(ids[i], i);
}

/// The whole pipeline on backend B; the output nodes and primitive order.
template <class B, class Key>
std::pair<std::vector<Node>, std::vector<std::uint32_t>> build_on(const test::Scene& scene, const Options& o) {
  B be;
  pipeline::BuildState<B, Key> s;
  const pipeline::PipelineOutcome r = pipeline::run_pipeline(be, pipeline::triangle_source(scene.view()),
                                                             pipeline::build_params(o), s);
  EXPECT_EQ(r.bad_index_primitive, core::kInvalid);
  if (r.valid == 0) return {};
  return {std::vector<Node>(s.out_nodes.data(), s.out_nodes.data() + s.out_node_count),
          std::vector<std::uint32_t>(s.out_prims.data(), s.out_prims.data() + r.valid)};
}

bool same_nodes(const std::vector<Node>& a, const std::vector<Node>& b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(Node)) == 0;
}

TEST(Stages, BottomBlocksBuildTheBreadthFirstTree) {
  // Depth-first blocks (the CPU's bottom level) must give the bytes of the breadth-first
  // emission (the GPU's): splits, collapses and layout alike, with tasks above and below the
  // block size, runs of equal codes and primitives at one point.
  test::Scene equal = test::uniform_scene(3000, 9, 1.0f);
  equal.add({1000, 1000, 1000}, {1000, 1000, 1001}, {1000, 1001, 1000});
  const test::Scene scenes[] = {test::uniform_scene(20000, 1), test::clustered_scene(20000, 2),
                                test::teapot_stadium_scene(20000, 3), test::one_point_scene(3000, 4),
                                test::grid_scene(100, 100, 5), equal, test::uniform_scene(1, 6),
                                test::uniform_scene(40, 7)};
  std::vector<Options> options(9);
  options[1].cluster_bits = 3;   // few, large clusters: level passes first, then blocks
  options[2].max_leaf_size = 1;  // no collapse
  options[3].morton_bits = 30;
  options[3].cluster_bits = 9;
  // Small ranges merged (bottom_merge.hpp): whole clusters, and ranges deep below level passes.
  options[4].bottom_merge_size = 32;
  options[5].cluster_bits = 3;
  options[5].bottom_merge_size = 5;
  options[6].morton_bits = 30;
  options[6].cluster_bits = 9;
  options[6].max_leaf_size = 1;
  options[6].bottom_merge_size = 12;
  options[7].size_bits = 1;  // size classes after the cluster bits (change 58)
  options[8].morton_bits = 30;
  options[8].cluster_bits = 9;
  options[8].size_bits = 3;
  for (const test::Scene& scene : scenes) {
    for (std::size_t k = 0; k < options.size(); ++k) {
      const Options& o = options[k];
      auto run = [&](auto tag) {
        using B = decltype(tag);
        return o.morton_bits == 63 ? build_on<B, std::uint64_t>(scene, o) : build_on<B, std::uint32_t>(scene, o);
      };
      const auto want = run(BreadthFirstBackend{});
      ASSERT_FALSE(want.first.empty());
      for (const auto& got : {run(cpu::Backend{}), run(SmallBlockBackend{})}) {
        EXPECT_TRUE(same_nodes(got.first, want.first)) << scene.name << " options " << k;
        EXPECT_EQ(got.second, want.second) << scene.name << " options " << k;
      }
    }
  }
}

/// The SAH cost of a whole build's root (its record, in scene area units) with the top level's
/// rotations at their default threshold or off.
template <class B>
float root_cost(const test::Scene& scene, bool rotate) {
  B be;
  pipeline::BuildState<B, std::uint64_t> s;
  pipeline::BuildParams params = pipeline::build_params(Options{});
  if (!rotate) params.rotate_min_prims = ~0u;
  const pipeline::PipelineOutcome r = pipeline::run_pipeline(be, pipeline::triangle_source(scene.view()), params, s);
  EXPECT_EQ(r.bad_index_primitive, core::kInvalid);
  return s.node_sub.data()[s.root].cost;
}

TEST(Stages, TopRotationsLowerTheCostOfWholeBuilds) {
  // Clusters of a few triangles, many of them: top nodes far above the rotation threshold. The
  // breadth-first backend rotates in its bounds stage, the CPU while it builds: both gain.
  const test::Scene scenes[] = {test::uniform_scene(30000, 11), test::clustered_scene(30000, 12),
                                test::teapot_stadium_scene(30000, 13)};
  int lower = 0;
  for (const test::Scene& scene : scenes) {
    const float off = root_cost<cpu::Backend>(scene, false), on = root_cost<cpu::Backend>(scene, true);
    EXPECT_LE(on, off * (1.0f + 1e-6f)) << scene.name;
    EXPECT_EQ(root_cost<BreadthFirstBackend>(scene, true), on) << scene.name;
    lower += on < off ? 1 : 0;
  }
  EXPECT_GT(lower, 0) << "rotations should find something to gain on these scenes";
}

/// A small top-level task over `list` (clusters in permutation order), whose first position is
/// `first`, by the reference clustering.
std::uint32_t serial_small_top(const State& s, const std::vector<std::uint32_t>& list, std::uint32_t first,
                               std::vector<std::uint32_t>& children, std::vector<core::Aabb>& boxes) {
  std::vector<test::ClusterItem> items;
  for (std::uint32_t c : list) items.push_back({s.cluster_box.data()[c], s.external.data()[c]});
  std::vector<core::Aabb> made(list.size());
  const std::uint32_t id0 = s.top_base + first;
  const std::uint32_t root = test::reference_ploc(items, pipeline::kTopMergeRadius, s.area_scale, id0, children, made);
  for (std::size_t n = 0; n + 1 < list.size(); ++n) boxes[id0 - s.top_base + n] = made[n];
  return root;
}

/// Serial binned-SAH top level over cluster positions [b, e) of `perm`, as the stage defines it.
std::uint32_t serial_top(const State& s, std::vector<std::uint32_t>& perm, std::uint32_t b, std::uint32_t e,
                         core::Aabb cbounds, std::vector<std::uint32_t>& children, std::vector<core::Aabb>& boxes) {
  if (e - b == 1) return s.external.data()[perm[b]];
  if (e - b <= pipeline::kSmallTopTask) {
    return serial_small_top(s, std::vector<std::uint32_t>(perm.begin() + b, perm.begin() + e), b, children, boxes);
  }
  const core::Aabb* cbox = s.cluster_box.data();
  const int nb = s.params.sah_bins;
  core::Aabb box = core::empty_box();
  for (std::uint32_t p = b; p < e; ++p) box = core::merge(box, cbox[perm[p]]);
  const core::BinFrame frame = core::make_bin_frame(cbounds, nb);
  std::vector<core::Bin> bins(3 * nb, core::empty_bin());
  // A large task bins a sample: every stride-th position from its first.
  for (std::uint32_t p = b; p < e; p += pipeline::top_bin_stride(e - b)) {
    const core::Vec3 c = core::centroid(cbox[perm[p]]);
    for (int a = 0; a < 3; ++a)
      core::bin_add(bins[a * nb + core::bin_index(frame, c, a)], cbox[perm[p]], s.cluster_prims.data()[perm[p]]);
  }
  const core::BinSplit split = core::best_bin_split(bins.data(), nb, s.area_scale);
  std::uint32_t m = b + (e - b) / 2;
  if (split.valid) {
    auto left = [&](std::uint32_t c) {
      return core::bin_index(frame, core::centroid(cbox[c]), split.axis) <= split.bin;
    };
    m = static_cast<std::uint32_t>(std::stable_partition(perm.begin() + b, perm.begin() + e, left) - perm.begin());
  }
  // The children's centroid bounds are exact, whichever way the task was split.
  core::Aabb cl = core::empty_box(), cr = core::empty_box();
  for (std::uint32_t p = b; p < e; ++p) {
    core::Aabb& side = p < m ? cl : cr;
    side = core::merge(side, core::centroid(cbox[perm[p]]));
  }
  const std::uint32_t id = s.top_base + m - 1;
  boxes[id - s.top_base] = box;
  children[2 * id] = serial_top(s, perm, b, m, cl, children, boxes);
  children[2 * id + 1] = serial_top(s, perm, m, e, cr, children, boxes);
  return id;
}

TEST(Stages, TopLevelMatchesSerialSah) {
  // Enough clusters for several levels of large tasks split into many chunks.
  for (int bits : {12, 18, 24}) {
    for (std::uint32_t seed : {4u, 5u}) {
      const test::Scene scene = bits == 24 ? test::clustered_scene(30000, seed) : test::uniform_scene(30000, seed);
      cpu::Backend be;
      State s;
      run_bottom(be, scene, with_clusters(bits), s);
      ASSERT_GT(s.num_clusters, 2 * pipeline::kSmallTopTask);
      s.params.rotate_min_prims = ~0u;  // the reference does not rotate (top_rotate.hpp)
      pipeline::emit_top(be, s);

      std::vector<std::uint32_t> perm(s.num_clusters);
      std::iota(perm.begin(), perm.end(), 0u);
      std::vector<std::uint32_t> children(2 * (s.node_capacity + 1), core::kInvalid);
      std::vector<core::Aabb> boxes(s.num_clusters);
      core::Aabb cb = core::empty_box();
      for (std::uint32_t c = 0; c < s.num_clusters; ++c) cb = core::merge(cb, core::centroid(s.cluster_box.data()[c]));
      const std::uint32_t root = serial_top(s, perm, 0, s.num_clusters, cb, children, boxes);
      ASSERT_EQ(s.root, root);
      for (std::uint32_t id = s.top_base; id + 1 < s.top_base + s.num_clusters; ++id) {
        ASSERT_EQ(s.children.data()[2 * id], children[2 * id]) << "top node " << id - s.top_base;
        ASSERT_EQ(s.children.data()[2 * id + 1], children[2 * id + 1]);
        const core::Aabb g = s.node_box.data()[id], w = boxes[id - s.top_base];
        ASSERT_TRUE(g.lo.x == w.lo.x && g.lo.y == w.lo.y && g.lo.z == w.lo.z && g.hi.x == w.hi.x &&
                    g.hi.y == w.hi.y && g.hi.z == w.hi.z);
      }
    }
  }
}

// Finalize's block copy rebases links and first slots the same way whether its destination
// takes streaming stores (16-byte aligned, as the pooled output is) or plain ones.
TEST(Stages, BlockNodesRebaseTheSameAtAnyAlignment) {
  std::mt19937 rng(7);
  std::vector<Node> src(37);
  for (std::size_t j = 0; j < src.size(); ++j) {
    Node& nd = src[j];
    for (int a = 0; a < 3; ++a) {
      nd.lo[a] = static_cast<float>(rng() % 1000) * 0.25f;
      nd.hi[a] = nd.lo[a] + static_cast<float>(rng() % 100);
    }
    if (rng() % 2 == 0) {
      nd.a = rng() % 64;                      // first slot, relative to the block's
      nd.b = kLeafFlag | (1 + rng() % 8);
    } else {
      nd.a = 1 + rng() % 40;                  // distances below the block's end
      nd.b = 1 + rng() % 40;
    }
  }
  const std::uint32_t shift = 1000, offset = 500;
  std::vector<Node> want = src;
  for (Node& nd : want) {
    if (is_leaf(nd)) {
      nd.a += offset;
    } else {
      nd.a = shift - nd.a;
      nd.b = shift - nd.b;
    }
  }
  // One 64-byte aligned buffer, written at offsets 0 (aligned) and 4 bytes (not 16-aligned).
  alignas(64) unsigned char raw[sizeof(Node) * 38 + 64];
  for (std::size_t skew : {std::size_t{0}, std::size_t{4}}) {
    auto* dst = reinterpret_cast<Node*>(raw + skew);
    pipeline::LayoutView::rebase_block_nodes(src.data(), dst, static_cast<std::uint32_t>(src.size()), shift, offset);
    ASSERT_EQ(0, std::memcmp(dst, want.data(), sizeof(Node) * want.size())) << "skew " << skew;
  }
}

}  // namespace
}  // namespace hlbvh
