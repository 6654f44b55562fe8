// The CUDA backend against the CPU backend: byte-identical trees for every scene kind, both key
// widths, several leaf sizes and option sets; boxes; device-pointer input; errors and memory.
// Without a CUDA device every GPU test skips with one line; without the CUDA backend in the
// library the tests still compile, and `CudaUnavailable` checks the error a user then gets.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdint>
#include <cstring>
#include <limits>
#include <numeric>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include "backend/cpu/cpu_backend.hpp"
#include "hlbvh/cuda.hpp"
#include "hlbvh/hlbvh.hpp"
#include "hlbvh/mesh_io.hpp"
#include "pipeline/build_params.hpp"
#include "pipeline/run_pipeline.hpp"
#include "support/scenes.hpp"
#include "support/shipped_scene.hpp"

#if HLBVH_TESTS_CUDA
#include <cuda_runtime.h>
#endif

namespace hlbvh {
namespace {

constexpr const char* kNoDevice = "no CUDA device: GPU test skipped";

#define HLBVH_SKIP_WITHOUT_DEVICE() \
  if (!::hlbvh::cuda_available()) GTEST_SKIP() << kNoDevice

Options on(Options o, Backend b) {
  o.backend = b;
  return o;
}

/// Equal nodes and primitive order, byte for byte; names the first difference.
::testing::AssertionResult same_bytes(const Bvh& cpu, const Bvh& gpu) {
  if (cpu.nodes.size() != gpu.nodes.size())
    return ::testing::AssertionFailure() << "node counts differ: cpu " << cpu.nodes.size() << ", cuda "
                                         << gpu.nodes.size();
  if (cpu.prim_order.size() != gpu.prim_order.size())
    return ::testing::AssertionFailure() << "prim_order sizes differ: cpu " << cpu.prim_order.size() << ", cuda "
                                         << gpu.prim_order.size();
  for (std::size_t i = 0; i < cpu.nodes.size(); ++i) {
    if (std::memcmp(&cpu.nodes[i], &gpu.nodes[i], sizeof(Node)) != 0) {
      const Node& a = cpu.nodes[i];
      const Node& b = gpu.nodes[i];
      return ::testing::AssertionFailure()
             << "node " << i << " of " << cpu.nodes.size() << " differs: cpu (a " << a.a << ", b " << b.b
             << ", lo " << a.lo[0] << " " << a.lo[1] << " " << a.lo[2] << ") cuda (a " << b.a << ", b " << b.b
             << ", lo " << b.lo[0] << " " << b.lo[1] << " " << b.lo[2] << ")";
    }
  }
  if (!cpu.prim_order.empty() &&
      std::memcmp(cpu.prim_order.data(), gpu.prim_order.data(), cpu.prim_order.size() * sizeof(std::uint32_t)) != 0) {
    std::size_t i = 0;
    while (cpu.prim_order[i] == gpu.prim_order[i]) ++i;
    return ::testing::AssertionFailure() << "prim_order[" << i << "] differs: cpu " << cpu.prim_order[i]
                                         << ", cuda " << gpu.prim_order[i];
  }
  if (cpu.max_leaf_size != gpu.max_leaf_size || cpu.input_primitives != gpu.input_primitives)
    return ::testing::AssertionFailure() << "max_leaf_size or input_primitives differ";
  return ::testing::AssertionSuccess();
}

struct OptionSet {
  const char* name;
  int morton_bits;
  int cluster_bits;
  int sah_bins;
  int max_leaf_size;
  float traversal_cost = 1.0f;
  float intersection_cost = 1.0f;
  int bottom_merge_size = 0;
  int size_bits = Options{}.size_bits;
  int extra_cluster_bits = Options{}.extra_cluster_bits;
  bool fit_cells = Options{}.fit_cells;
};

const std::vector<OptionSet>& option_sets() {
  static const std::vector<OptionSet> sets = {
      {"30bit/leaf1", 30, 18, 16, 1},
      {"30bit/leaf4", 30, 18, 16, 4},
      {"30bit/leaf8", 30, 18, 16, 8},
      {"63bit/leaf8", 63, 18, 16, 8},
      {"63bit/leaf16/quality", 63, 21, 32, 16},
      {"63bit/merge32", 63, 20, 16, 8, 1.0f, 1.0f, 32},
      {"30bit/cluster9/merge5/leaf1", 30, 9, 16, 1, 1.0f, 1.0f, 5},
      {"63bit/size1", 63, 20, 16, 8, 1.0f, 1.0f, 0, 1},
      {"30bit/size3", 30, 9, 16, 4, 1.0f, 1.0f, 0, 3},
      {"63bit/cluster3/extra4", 63, 3, 16, 8, 1.0f, 1.0f, 0, 0, 4},
      {"fast/size2", 30, 15, 8, 8, 1.0f, 1.0f, 0, 2},
      {"63bit/cubic", 63, 20, 16, 8, 1.0f, 1.0f, 0, 0, 2, false},
      {"one_cluster", 30, 0, 16, 4},
      {"every_code_a_cluster/64bins", 30, 30, 64, 2},
      {"63bit/every_code_a_cluster/2bins/leaf1024", 63, 63, 2, 1024},
      {"30bit/costs", 30, 12, 12, 32, 0.25f, 3.0f},
  };
  return sets;
}

Options options_of(const OptionSet& s) {
  Options o;
  o.morton_bits = s.morton_bits;
  o.cluster_bits = s.cluster_bits;
  o.sah_bins = s.sah_bins;
  o.max_leaf_size = s.max_leaf_size;
  o.traversal_cost = s.traversal_cost;
  o.intersection_cost = s.intersection_cost;
  o.bottom_merge_size = s.bottom_merge_size;
  o.size_bits = s.size_bits;
  o.extra_cluster_bits = s.extra_cluster_bits;
  o.fit_cells = s.fit_cells;
  return o;
}

/// Builds on both backends and expects the same bytes, a valid GPU tree and the same statistics.
void expect_same_tree(const TriangleMeshView& view, const Options& o, const std::string& what) {
  const Bvh cpu = build(view, on(o, Backend::cpu));
  const Bvh gpu = build(view, on(o, Backend::cuda));
  EXPECT_TRUE(same_bytes(cpu, gpu)) << what;
  const ValidationResult v = validate(gpu, view);
  EXPECT_TRUE(v.ok) << what << ": " << v.message;
  EXPECT_EQ(gpu.stats.backend, "cuda") << what;
  EXPECT_EQ(gpu.stats.excluded, cpu.stats.excluded) << what;
  EXPECT_EQ(gpu.stats.clusters, cpu.stats.clusters) << what;
  EXPECT_EQ(gpu.stats.cluster_bits, cpu.stats.cluster_bits) << what;
  for (int a = 0; a < 3; ++a) EXPECT_EQ(gpu.stats.cell_stretch[a], cpu.stats.cell_stretch[a]) << what;
  EXPECT_EQ(gpu.stats.morton_collision_rate, cpu.stats.morton_collision_rate) << what;
  if (view.triangle_count() > 0) EXPECT_GT(gpu.stats.peak_bytes, 0u) << what;
}

void expect_same_tree(const BoxesView& view, const Options& o, const std::string& what) {
  const Bvh cpu = build_boxes(view, on(o, Backend::cpu));
  const Bvh gpu = build_boxes(view, on(o, Backend::cuda));
  EXPECT_TRUE(same_bytes(cpu, gpu)) << what;
  const ValidationResult v = validate(gpu, view);
  EXPECT_TRUE(v.ok) << what << ": " << v.message;
  EXPECT_EQ(gpu.stats.excluded, cpu.stats.excluded) << what;
}

constexpr int kPropertyScenes = 40;

const std::vector<test::Scene>& property_scenes() {
  static const std::vector<test::Scene> scenes = test::property_scenes(kPropertyScenes, 20240611u);
  return scenes;
}

const Mesh& bunny() {
  static const Mesh mesh = load_mesh(hlbvh::test::shipped_scene("bunny.ply"));
  return mesh;
}

// ---------------------------------------------------------------------------------------------
// The same tree as the CPU backend

class CudaMatchesCpu : public ::testing::TestWithParam<int> {
 protected:
  void SetUp() override { HLBVH_SKIP_WITHOUT_DEVICE(); }
};

TEST_P(CudaMatchesCpu, Triangles) {
  const test::Scene& scene = property_scenes()[static_cast<std::size_t>(GetParam())];
  for (const OptionSet& s : option_sets()) expect_same_tree(scene.view(), options_of(s), scene.name + " " + s.name);
}

TEST_P(CudaMatchesCpu, Boxes) {
  const test::Scene& scene = property_scenes()[static_cast<std::size_t>(GetParam())];
  const test::BoxSet boxes = test::boxes_of(scene, /*invert=*/true, static_cast<std::uint32_t>(GetParam()) + 1);
  for (const OptionSet& s : option_sets()) expect_same_tree(boxes.view(), options_of(s), boxes.name + " " + s.name);
}

INSTANTIATE_TEST_SUITE_P(CudaPropertyScenes, CudaMatchesCpu, ::testing::Range(0, kPropertyScenes));

class CudaTest : public ::testing::Test {
 protected:
  void SetUp() override { HLBVH_SKIP_WITHOUT_DEVICE(); }
};

TEST_F(CudaTest, BunnyMatchesCpu) {
  for (const OptionSet& s : option_sets()) expect_same_tree(bunny().view(), options_of(s), std::string("bunny ") + s.name);
}

TEST_F(CudaTest, LargeScenesMatchCpu) {
  // Sizes where every reduction has many blocks and the top level has many large tasks.
  const test::Scene scenes[] = {test::uniform_scene(300000, 1), test::clustered_scene(200000, 2),
                                test::teapot_stadium_scene(100000, 3), test::one_point_scene(5000, 4),
                                test::sliver_scene(50000, 5), test::nan_scene(100000, 6),
                                test::grid_scene(300, 300, 7), test::grid_scene(300, 300, 9, 8.0f),
                                test::indexed_copy(test::huge_scene(50000, 8))};
  for (const test::Scene& scene : scenes) {
    for (int bits : {30, 63}) {
      Options o;
      o.morton_bits = bits;
      expect_same_tree(scene.view(), o, scene.name + " morton " + std::to_string(bits));
    }
  }
}

TEST_F(CudaTest, RepeatedBuildsGiveTheSameBytes) {
  Options o = on(Options{}, Backend::cuda);
  const Bvh first = build(bunny().view(), o);
  for (int i = 0; i < 3; ++i) EXPECT_TRUE(same_bytes(first, build(bunny().view(), o))) << "run " << i;
}

TEST_F(CudaTest, AutomaticBackendPicksTheGpu) {
  const Bvh bvh = build(bunny().view(), on(Options{}, Backend::automatic));
  EXPECT_EQ(bvh.stats.backend, "cuda");
  EXPECT_TRUE(same_bytes(build(bunny().view()), bvh));
}

TEST_F(CudaTest, EmptyAndAllInvalidInputGiveEmptyTrees) {
  const test::Scene empty = test::uniform_scene(0, 1);
  test::Scene all_nan = test::uniform_scene(50, 2);
  for (float& v : all_nan.vertices) v = std::numeric_limits<float>::quiet_NaN();
  for (const test::Scene* s : {&empty, static_cast<const test::Scene*>(&all_nan)}) {
    const Bvh gpu = build(s->view(), on(Options{}, Backend::cuda));
    EXPECT_TRUE(gpu.empty()) << s->name;
    EXPECT_TRUE(gpu.prim_order.empty()) << s->name;
    EXPECT_EQ(gpu.stats.excluded, s->triangle_count()) << s->name;
    EXPECT_TRUE(same_bytes(build(s->view()), gpu)) << s->name;
  }
}

TEST_F(CudaTest, IndexOutOfRangeGivesTheCpuMessage) {
  test::Scene scene = test::grid_scene(20, 20, 3);
  scene.indices[3 * 77 + 1] = static_cast<std::uint32_t>(scene.vertices.size());  // out of range
  scene.indices[3 * 500 + 2] = 1u << 30;                                            // a later one
  std::string cpu_message, gpu_message;
  try {
    (void)build(scene.view());
  } catch (const InvalidInput& e) {
    cpu_message = e.what();
  }
  try {
    (void)build(scene.view(), on(Options{}, Backend::cuda));
  } catch (const InvalidInput& e) {
    gpu_message = e.what();
  }
  EXPECT_NE(cpu_message.find("triangle 77"), std::string::npos) << cpu_message;
  EXPECT_EQ(cpu_message, gpu_message);
}

TEST_F(CudaTest, StatsNameTheBackendAndTheStages) {
  const Bvh bvh = build(bunny().view(), on(Options{}, Backend::cuda));
  EXPECT_EQ(bvh.stats.backend, "cuda");
  EXPECT_EQ(bvh.stats.builder, "hlbvh");
  ASSERT_FALSE(bvh.stats.stages_ms.empty());
  EXPECT_EQ(bvh.stats.stages_ms.front().first, "upload");
  EXPECT_EQ(bvh.stats.stages_ms.back().first, "download");
  double sum = 0;
  for (const auto& [name, ms] : bvh.stats.stages_ms) sum += ms;
  EXPECT_DOUBLE_EQ(sum, bvh.stats.build_ms);
  EXPECT_GT(bvh.stats.peak_bytes, bunny().num_triangles() * 24);  // at least the boxes
}

// ---------------------------------------------------------------------------------------------
// Device-resident input and output

#if HLBVH_TESTS_CUDA

void cuda_ok(cudaError_t e, const char* what) {
  if (e != cudaSuccess) throw std::runtime_error(std::string(what) + ": " + cudaGetErrorString(e));
}

/// A device copy of a host array, freed on destruction.
template <class T>
class DeviceArray {
 public:
  explicit DeviceArray(const std::vector<T>& host) : n_(host.size()) {
    if (n_ == 0) return;
    cuda_ok(cudaMalloc(reinterpret_cast<void**>(&p_), n_ * sizeof(T)), "cudaMalloc");
    cuda_ok(cudaMemcpy(p_, host.data(), n_ * sizeof(T), cudaMemcpyHostToDevice), "cudaMemcpy");
  }
  DeviceArray(const DeviceArray&) = delete;
  DeviceArray& operator=(const DeviceArray&) = delete;
  ~DeviceArray() {
    if (p_) (void)cudaFree(p_);
  }
  [[nodiscard]] T* get() const { return p_; }

 private:
  T* p_ = nullptr;
  std::size_t n_ = 0;
};

/// A triangle mesh copied to the device, and its view with device pointers.
struct DeviceMesh {
  DeviceArray<float> vertices;
  DeviceArray<std::uint32_t> indices;
  TriangleMeshView view;
  DeviceMesh(const std::vector<float>& v, const std::vector<std::uint32_t>& idx, bool indexed)
      : vertices(v), indices(indexed ? idx : std::vector<std::uint32_t>{}) {
    view.vertices = vertices.get();
    view.num_vertices = v.size() / 3;
    view.indices = indexed ? indices.get() : nullptr;
    view.num_triangles = indexed ? idx.size() / 3 : 0;
  }
};

/// Delegates to the default resource until `limit` bytes are live; records the peak.
class LimitedResource final : public cuda::MemoryResource {
 public:
  explicit LimitedResource(std::size_t limit) : limit_(limit) {}
  void* allocate(std::size_t bytes, void* stream) override {
    if (live_ + bytes > limit_) {
      ++refused_;
      return nullptr;
    }
    void* p = cuda::default_memory_resource()->allocate(bytes, stream);
    if (p) {
      live_ += bytes;
      peak_ = std::max(peak_, live_);
    }
    return p;
  }
  void deallocate(void* p, std::size_t bytes, void* stream) noexcept override {
    cuda::default_memory_resource()->deallocate(p, bytes, stream);
    live_ -= bytes;
  }
  std::size_t live_ = 0, peak_ = 0, refused_ = 0;

 private:
  std::size_t limit_;
};

TEST_F(CudaTest, DevicePointerInputEqualsHostInput) {
  const Mesh& m = bunny();
  const test::Scene soup = test::clustered_scene(20000, 9);
  struct Case {
    std::string name;
    const std::vector<float>* vertices;
    const std::vector<std::uint32_t>* indices;
    bool indexed;
    TriangleMeshView host;
  };
  const Case cases[] = {{"bunny", &m.vertices, &m.indices, true, m.view()},
                        {soup.name, &soup.vertices, &soup.indices, false, soup.view()}};
  for (const Case& c : cases) {
    const DeviceMesh dm(*c.vertices, *c.indices, c.indexed);
    for (int bits : {30, 63}) {
      Options o;
      o.morton_bits = bits;
      o.max_leaf_size = 4;
      const cuda::DeviceBvh d = cuda::build_device(dm.view, o);
      ASSERT_FALSE(d.empty());
      EXPECT_EQ(d.stats().backend, "cuda");
      EXPECT_EQ(d.input_primitives(), c.host.triangle_count());
      const Bvh from_device = d.download();
      EXPECT_TRUE(same_bytes(build(c.host, o), from_device)) << c.name << " " << bits;
      EXPECT_TRUE(same_bytes(build(c.host, on(o, Backend::cuda)), from_device)) << c.name << " " << bits;
      EXPECT_TRUE(validate(from_device, c.host).ok) << c.name;
    }
  }
}

TEST_F(CudaTest, DeviceBoxesOnAUserStream) {
  const test::BoxSet boxes = test::boxes_of(test::uniform_scene(30000, 4), /*invert=*/true);
  const DeviceArray<float> lo(boxes.lo), hi(boxes.hi);
  cudaStream_t stream = nullptr;
  ASSERT_EQ(cudaStreamCreateWithFlags(&stream, cudaStreamNonBlocking), cudaSuccess);
  {
    cuda::DeviceContext ctx;
    ctx.stream = stream;
    const cuda::DeviceBvh d = cuda::build_device(BoxesView{lo.get(), hi.get(), boxes.count()}, Options{}, ctx);
    EXPECT_TRUE(same_bytes(build_boxes(boxes.view()), d.download()));
  }  // freed on the stream before it goes
  ASSERT_EQ(cudaStreamDestroy(stream), cudaSuccess);
}

TEST_F(CudaTest, DeviceBvhMovesAndResets) {
  const Mesh& m = bunny();
  const DeviceMesh dm(m.vertices, m.indices, true);
  cuda::DeviceBvh a = cuda::build_device(dm.view);
  const Node* nodes = a.nodes();
  const std::size_t count = a.node_count();
  cuda::DeviceBvh b(std::move(a));
  EXPECT_TRUE(a.empty());
  EXPECT_EQ(a.nodes(), nullptr);
  EXPECT_EQ(b.nodes(), nodes);
  EXPECT_EQ(b.node_count(), count);
  cuda::DeviceBvh c;
  c = std::move(b);
  EXPECT_EQ(c.nodes(), nodes);
  EXPECT_TRUE(same_bytes(build(m.view()), c.download()));
  c.reset();
  EXPECT_TRUE(c.empty());
  EXPECT_TRUE(c.download().nodes.empty());
}

TEST_F(CudaTest, DeviceIndexOutOfRangeGivesTheCpuMessage) {
  test::Scene scene = test::grid_scene(10, 10, 5);
  scene.indices[3 * 42] = 999999;
  const DeviceMesh dm(scene.vertices, scene.indices, true);
  std::string cpu_message, gpu_message;
  try {
    (void)build(scene.view());
  } catch (const InvalidInput& e) {
    cpu_message = e.what();
  }
  try {
    (void)cuda::build_device(dm.view);
  } catch (const InvalidInput& e) {
    gpu_message = e.what();
  }
  EXPECT_NE(cpu_message.find("999999"), std::string::npos) << cpu_message;
  EXPECT_EQ(cpu_message, gpu_message);
}

TEST_F(CudaTest, BuildDeviceRejectsHostPointers) {
  int device = 0, pageable = 0;
  ASSERT_EQ(cudaGetDevice(&device), cudaSuccess);
  ASSERT_EQ(cudaDeviceGetAttribute(&pageable, cudaDevAttrPageableMemoryAccess, device), cudaSuccess);
  if (pageable) GTEST_SKIP() << "this device reads pageable host memory: host pointers are valid input";
  EXPECT_THROW((void)cuda::build_device(bunny().view()), InvalidInput);
}

TEST_F(CudaTest, OutOfMemoryThrowsAndFreesEverything) {
  const Mesh& m = bunny();
  const DeviceMesh dm(m.vertices, m.indices, true);
  for (std::size_t limit : {std::size_t{0}, std::size_t{4096}, std::size_t{1} << 20, std::size_t{3} << 20}) {
    LimitedResource r(limit);
    cuda::DeviceContext ctx;
    ctx.memory = &r;
    EXPECT_THROW((void)cuda::build_device(dm.view, Options{}, ctx), OutOfMemory) << "limit " << limit;
    EXPECT_GT(r.refused_, 0u);
    EXPECT_EQ(r.live_, 0u) << "a failed build must free what it took (limit " << limit << ")";
  }
  // Nothing sticky: the next builds succeed, and the resource sees exactly the reported peak.
  LimitedResource r(std::size_t{1} << 34);
  cuda::DeviceContext ctx;
  ctx.memory = &r;
  {
    const cuda::DeviceBvh d = cuda::build_device(dm.view, Options{}, ctx);
    EXPECT_EQ(d.stats().peak_bytes, r.peak_);
    EXPECT_TRUE(same_bytes(build(m.view()), d.download()));
    EXPECT_GT(r.live_, 0u);  // the tree itself
  }
  EXPECT_EQ(r.live_, 0u);
  EXPECT_TRUE(same_bytes(build(m.view()), build(m.view(), on(Options{}, Backend::cuda))));
}

TEST_F(CudaTest, AResourceThatThrowsPropagates) {
  struct Throwing final : cuda::MemoryResource {
    void* allocate(std::size_t, void*) override { throw OutOfMemory("test resource: no memory"); }
    void deallocate(void*, std::size_t, void*) noexcept override {}
  } r;
  const DeviceMesh dm(bunny().vertices, bunny().indices, true);
  cuda::DeviceContext ctx;
  ctx.memory = &r;
  EXPECT_THROW((void)cuda::build_device(dm.view, Options{}, ctx), OutOfMemory);
}

#endif  // HLBVH_TESTS_CUDA

// ---------------------------------------------------------------------------------------------
// The CUDA backend's choices, emulated on the host (runs everywhere, GPU or not)

/// The CPU backend with what the CUDA backend does differently: the top level bins one cluster
/// per work item (kTopChunk = 1, a path the CPU backend never takes); the queue push aggregates
/// warps of 32 lanes (inclusive scan of the counts, one "atomic" per warp) and appends the warps
/// in a random order, as the atomics may on a GPU; reductions are split like the CUDA kernel's
/// (grid-stride blocks of 256, a tree in each block, then a tree over the partials).
class GpuLikeBackend : public cpu::Backend {
 public:
  static constexpr std::uint32_t kTopChunk = 1;
  static constexpr std::uint32_t kPrepareChunk = 1;
  static constexpr std::uint32_t kBottomBlock = 0;
  static constexpr std::uint32_t kTopBlockMax = 0;
  explicit GpuLikeBackend(std::uint32_t seed) : rng_(seed) {}

  template <class Task, int K, class F>
  std::uint32_t push_queue(std::uint32_t n, F f, Task* out, std::uint32_t /*grain*/ = 0) {
    const std::uint32_t warps = (n + 31) / 32;
    std::vector<std::uint32_t> order(warps);
    std::iota(order.begin(), order.end(), 0u);
    std::shuffle(order.begin(), order.end(), rng_);
    std::uint32_t counter = 0;
    for (const std::uint32_t w : order) {
      core::Emit<Task, K> em[32];
      std::uint32_t incl[32];
      for (std::uint32_t lane = 0; lane < 32; ++lane) {
        const std::uint32_t i = w * 32 + lane;
        if (i < n) em[lane] = f(i);
        incl[lane] = em[lane].count + (lane > 0 ? incl[lane - 1] : 0u);
      }
      const std::uint32_t base = counter;  // lane 31's atomicAdd
      counter += incl[31];
      for (std::uint32_t lane = 0; lane < 32; ++lane) {
        const std::uint32_t offset = base + incl[lane] - em[lane].count;
        for (std::uint32_t j = 0; j < em[lane].count; ++j) out[offset + j] = em[lane].items[j];
      }
    }
    return counter;
  }

  template <class T, class Map, class Op>
  [[nodiscard]] T reduce(std::uint32_t n, T identity, Map map, Op op, std::uint32_t /*grain*/ = 0) {
    if (n == 0) return identity;
    const std::uint32_t blocks = std::min<std::uint32_t>((n + 255) / 256, 7);  // an odd grid, to mix
    std::vector<T> partial(blocks, identity);
    for (std::uint32_t b = 0; b < blocks; ++b) {
      std::vector<T> lanes(256, identity);
      for (std::uint32_t t = 0; t < 256; ++t) {
        for (std::uint64_t i = std::uint64_t{b} * 256 + t; i < n; i += std::uint64_t{blocks} * 256)
          lanes[t] = op(lanes[t], map(static_cast<std::uint32_t>(i)));
      }
      for (std::uint32_t s = 128; s > 0; s >>= 1) {
        for (std::uint32_t t = 0; t < s; ++t) lanes[t] = op(lanes[t], lanes[t + s]);
      }
      partial[b] = lanes[0];
    }
    T acc = identity;
    for (const T& p : partial) acc = op(acc, p);
    return acc;
  }

 private:
  std::mt19937 rng_;
};

/// Builds with the emulation; the output in the same form as a Bvh.
template <class Key, class Src>
Bvh build_gpu_like(const Src& src, const Options& o, std::uint32_t seed) {
  GpuLikeBackend be(seed);
  pipeline::BuildState<GpuLikeBackend, Key> state;
  const pipeline::PipelineOutcome r = pipeline::run_pipeline(be, src, pipeline::build_params(o), state);
  Bvh bvh;
  bvh.max_leaf_size = static_cast<std::uint32_t>(o.max_leaf_size);
  bvh.input_primitives = src.count;
  if (r.bad_index_primitive == core::kInvalid && r.valid > 0) {
    bvh.nodes.assign(state.out_nodes.data(), state.out_nodes.data() + state.out_node_count);
    bvh.prim_order.assign(state.out_prims.data(), state.out_prims.data() + r.valid);
  }
  return bvh;
}

template <class Src>
Bvh build_gpu_like(const Src& src, const Options& o, std::uint32_t seed) {
  return o.morton_bits == 63 ? build_gpu_like<std::uint64_t>(src, o, seed)
                             : build_gpu_like<std::uint32_t>(src, o, seed);
}

TEST(GpuPathOnHost, PropertyScenesMatchTheCpuBackend) {
  std::uint32_t seed = 1;
  for (const test::Scene& scene : property_scenes()) {
    for (const OptionSet& s : option_sets()) {
      const Options o = options_of(s);
      const Bvh gpu_like = build_gpu_like(pipeline::triangle_source(scene.view()), o, seed++);
      EXPECT_TRUE(same_bytes(build(scene.view(), o), gpu_like)) << scene.name << " " << s.name;
    }
  }
}

TEST(GpuPathOnHost, BoxesAndLargerScenesMatchTheCpuBackend) {
  std::uint32_t seed = 100;
  const test::Scene scenes[] = {test::uniform_scene(60000, 1), test::clustered_scene(40000, 2),
                                test::teapot_stadium_scene(20000, 3), test::one_point_scene(3000, 4),
                                test::grid_scene(150, 150, 5), test::grid_scene(150, 150, 6, 8.0f)};
  for (const test::Scene& scene : scenes) {
    for (const OptionSet& s : {option_sets()[2], option_sets()[3], option_sets()[7]}) {
      const Options o = options_of(s);
      EXPECT_TRUE(same_bytes(build(scene.view(), o), build_gpu_like(pipeline::triangle_source(scene.view()), o, seed++)))
          << scene.name << " " << s.name;
      const test::BoxSet boxes = test::boxes_of(scene, /*invert=*/true);
      EXPECT_TRUE(same_bytes(build_boxes(boxes.view(), o), build_gpu_like(pipeline::box_source(boxes.view()), o, seed++)))
          << boxes.name << " " << s.name;
    }
  }
  const Options o;
  EXPECT_TRUE(same_bytes(build(bunny().view(), o), build_gpu_like(pipeline::triangle_source(bunny().view()), o, 7)));
}

// ---------------------------------------------------------------------------------------------
// Without CUDA (no backend in the library, or no device): a clear error, never a crash

TEST(CudaUnavailable, CudaBackendThrowsAClearError) {
  if (cuda_available()) GTEST_SKIP() << "a CUDA device is present";
  const test::Scene scene = test::uniform_scene(100, 1);
  try {
    (void)build(scene.view(), on(Options{}, Backend::cuda));
    ADD_FAILURE() << "expected InvalidOption";
  } catch (const InvalidOption& e) {
    EXPECT_NE(std::string(e.what()).find("cuda"), std::string::npos) << e.what();
  }
  const test::BoxSet boxes = test::boxes_of(scene);
  EXPECT_THROW((void)build_boxes(boxes.view(), on(Options{}, Backend::cuda)), InvalidOption);
  EXPECT_THROW((void)cuda::build_device(scene.view()), InvalidOption);
  EXPECT_THROW((void)cuda::build_device(boxes.view()), InvalidOption);
}

TEST(CudaUnavailable, AutomaticBackendFallsBackToTheCpu) {
  if (cuda_available()) GTEST_SKIP() << "a CUDA device is present";
  const test::Scene scene = test::uniform_scene(500, 2);
  const Bvh bvh = build(scene.view(), on(Options{}, Backend::automatic));
  EXPECT_EQ(bvh.stats.backend, "cpu");
  EXPECT_TRUE(same_bytes(build(scene.view()), bvh));
}

TEST(CudaUnavailable, EmptyDeviceBvhIsHarmless) {
  cuda::DeviceBvh d;
  EXPECT_TRUE(d.empty());
  EXPECT_EQ(d.nodes(), nullptr);
  EXPECT_TRUE(d.download().nodes.empty());
  cuda::DeviceBvh e(std::move(d));
  e.reset();
  EXPECT_TRUE(e.empty());
}

}  // namespace
}  // namespace hlbvh
