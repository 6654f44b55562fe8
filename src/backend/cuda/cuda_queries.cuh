// The CUDA kernels of the batched queries and of refit, and their host wrappers (declared in
// cuda_queries_entry.hpp). The kernels call the same __host__ __device__ code as the CPU batches
// (src/query), so both give the same bits (the device is compiled with --fmad=false like the host
// with -ffp-contract=off). Included once, at the end of cuda_build.cu.
#pragma once

#include <cuda_runtime.h>

#include <cstdint>
#include <string>
#include <vector>

#include "backend/cuda/cuda_backend.cuh"
#include "backend/cuda/cuda_queries_entry.hpp"
#include "hlbvh/build.hpp"
#include "hlbvh/errors.hpp"
#include "hlbvh/query.hpp"
#include "query/point_queries.hpp"
#include "query/ray_queries.hpp"
#include "query/refit_nodes.hpp"

namespace hlbvh::cuda {

namespace query_kernels {

inline constexpr unsigned kQueryBlock = 128;

/// Per-query outputs of a device batch besides the answers.
struct Outputs {
  std::uint32_t* nodes;     // per query, or null
  std::uint32_t* prims;     // per query, or null
  std::uint32_t* bad;       // one word: the smallest bad triangle
  std::uint32_t* overflow;  // [0]: count, then the queries that overflowed the stack
};

__device__ inline void finish(const Outputs& o, std::uint32_t i, query::TraceStatus st, const query::TraceCounters& c) {
  if (st == query::TraceStatus::overflow) {
    const std::uint32_t at = atomicAdd(o.overflow, 1u);
    o.overflow[1 + at] = i;
  }
  if (o.nodes) o.nodes[i] = c.nodes;
  if (o.prims) o.prims[i] = c.prims;
}

__global__ void __launch_bounds__(kQueryBlock)
    closest_hits(const Node* nodes, const std::uint32_t* order, pipeline::TriangleSource mesh, const Ray* rays,
                 std::uint32_t n, RayHit* out, Outputs o) {
  const std::uint32_t i = blockIdx.x * blockDim.x + threadIdx.x;
  if (i >= n) return;
  query::RayStackEntry stack[query::kStackCapacity];
  query::TraceCounters c;
  RayHit hit;
  const query::TraceStatus st =
      query::closest_hit(nodes, order, mesh, rays[i], stack, query::kStackCapacity, o.bad, hit, c);
  out[i] = hit;
  finish(o, i, st, c);
}

__global__ void __launch_bounds__(kQueryBlock)
    any_hits(const Node* nodes, const std::uint32_t* order, pipeline::TriangleSource mesh, const Ray* rays,
             std::uint32_t n, std::uint8_t* out, Outputs o) {
  const std::uint32_t i = blockIdx.x * blockDim.x + threadIdx.x;
  if (i >= n) return;
  query::RayStackEntry stack[query::kStackCapacity];
  query::TraceCounters c;
  bool hit;
  const query::TraceStatus st =
      query::any_hit(nodes, order, mesh, rays[i], stack, query::kStackCapacity, o.bad, hit, c);
  out[i] = hit ? 1 : 0;
  finish(o, i, st, c);
}

__global__ void __launch_bounds__(kQueryBlock)
    closest_points(const Node* nodes, const std::uint32_t* order, pipeline::TriangleSource mesh, const float* points,
                   std::uint32_t n, float max_distance, ClosestPoint* out, Outputs o) {
  const std::uint32_t i = blockIdx.x * blockDim.x + threadIdx.x;
  if (i >= n) return;
  query::PointStackEntry stack[query::kStackCapacity];
  query::TraceCounters c;
  ClosestPoint cp;
  const query::TraceStatus st = query::closest_point(nodes, order, mesh, points + 3 * static_cast<std::size_t>(i),
                                                     max_distance, stack, query::kStackCapacity, o.bad, cp, c);
  out[i] = cp;
  finish(o, i, st, c);
}

/// parent[child] for every inner node's two children.
__global__ void parents(const Node* nodes, std::uint32_t n, std::uint32_t* parent) {
  const std::uint32_t i = blockIdx.x * blockDim.x + threadIdx.x;
  if (i >= n || is_leaf(nodes[i])) return;
  parent[left_child(nodes[i])] = i;
  parent[right_child(nodes[i])] = i;
}

/// A node as written by another multiprocessor: loaded from L2, past this one's L1.
__device__ inline Node load_fresh(const Node* p) {
  const float4* q = reinterpret_cast<const float4*>(p);
  const float4 a = __ldcg(q), b = __ldcg(q + 1);
  Node n;
  n.lo[0] = a.x;
  n.lo[1] = a.y;
  n.lo[2] = a.z;
  n.hi[0] = a.w;
  n.hi[1] = b.x;
  n.hi[2] = b.y;
  n.a = __float_as_uint(b.z);
  n.b = __float_as_uint(b.w);
  return n;
}

/// One thread per leaf: its box, then up the tree; at each parent the second child to arrive
/// (arrival counted with an atomic) computes the parent's box, the first stops.
template <class Src>
__global__ void refit_up(Node* nodes, std::uint32_t n, const std::uint32_t* order, Src src, const std::uint32_t* parent,
                         std::uint32_t* arrived, std::uint32_t* bad) {
  const std::uint32_t i = blockIdx.x * blockDim.x + threadIdx.x;
  if (i >= n || !is_leaf(nodes[i])) return;
  const std::uint32_t p = query::refit_leaf(nodes[i], order, src);
  if (p != query::kNone) atomicMin(bad, p);
  std::uint32_t cur = i;
  while (cur != 0) {
    const std::uint32_t up = parent[cur];
    __threadfence();  // this subtree's boxes are visible before the arrival is
    if (atomicAdd(arrived + up, 1u) == 0) return;
    __threadfence();
    Node node = load_fresh(nodes + up);
    query::refit_inner(node, load_fresh(nodes + left_child(node)), load_fresh(nodes + right_child(node)));
    for (int k = 0; k < 3; ++k) {
      nodes[up].lo[k] = node.lo[k];
      nodes[up].hi[k] = node.hi[k];
    }
    cur = up;
  }
}

inline unsigned blocks_for(std::size_t n, unsigned block) { return static_cast<unsigned>((n + block - 1) / block); }

}  // namespace query_kernels

namespace {

/// A non-blocking stream for one host-memory call.
class QueryStream {
 public:
  QueryStream() { HLBVH_CUDA_CHECK(cudaStreamCreateWithFlags(&s_, cudaStreamNonBlocking)); }
  QueryStream(const QueryStream&) = delete;
  QueryStream& operator=(const QueryStream&) = delete;
  ~QueryStream() {
    if (s_ && cudaStreamDestroy(s_) != cudaSuccess) (void)cudaGetLastError();
  }
  [[nodiscard]] cudaStream_t get() const { return s_; }

 private:
  cudaStream_t s_ = nullptr;
};

std::uint32_t checked_queries(std::size_t count) {
  if (count >= 0xffffffffu)
    throw InvalidInput("backend cuda: " + std::to_string(count) + " queries in one batch (the limit is 2^32 - 2)");
  return static_cast<std::uint32_t>(count);
}

void require_query_device() {
  if (!cuda_available()) throw InvalidOption("backend cuda: no usable CUDA device for the queries");
}

template <class T>
Buffer<T> to_device(Backend& be, const T* host, std::size_t n) {
  Buffer<T> b = be.alloc<T>(n);
  be.upload(b.data(), host, n);
  return b;
}

/// The tree and the mesh in device memory.
struct DeviceScene {
  Buffer<Node> nodes;
  Buffer<std::uint32_t> order;
  Buffer<float> vertices;
  Buffer<std::uint32_t> indices;
  pipeline::TriangleSource mesh{};
};

DeviceScene upload_scene(Backend& be, const Bvh& bvh, const pipeline::TriangleSource& m) {
  DeviceScene s;
  s.nodes = to_device(be, bvh.nodes.data(), bvh.nodes.size());
  s.order = to_device(be, bvh.prim_order.data(), bvh.prim_order.size());
  s.vertices = to_device(be, m.vertices, 3 * static_cast<std::size_t>(m.num_vertices));
  if (m.indices) s.indices = to_device(be, m.indices, 3 * static_cast<std::size_t>(m.count));
  s.mesh = {s.vertices.data(), m.num_vertices, m.indices ? s.indices.data() : nullptr, m.count};
  return s;
}

/// The per-batch outputs in device memory, and their download.
struct DeviceOutputs {
  Buffer<std::uint32_t> nodes, prims, bad, overflow;
  query_kernels::Outputs view{};

  DeviceOutputs(Backend& be, std::uint32_t n, const QueryCounters& counters) {
    if (counters.nodes) nodes = be.alloc<std::uint32_t>(n);
    if (counters.prims) prims = be.alloc<std::uint32_t>(n);
    bad = be.alloc<std::uint32_t>(1);
    overflow = be.alloc<std::uint32_t>(static_cast<std::size_t>(n) + 1);
    HLBVH_CUDA_CHECK(cudaMemsetAsync(bad.data(), 0xff, sizeof(std::uint32_t), be.stream()));
    HLBVH_CUDA_CHECK(cudaMemsetAsync(overflow.data(), 0, sizeof(std::uint32_t), be.stream()));
    view = {nodes.data(), prims.data(), bad.data(), overflow.data()};
  }

  DeviceReport download(Backend& be, std::uint32_t n, const QueryCounters& counters) {
    DeviceReport r;
    if (counters.nodes) be.download(counters.nodes, nodes.data(), n);
    if (counters.prims) be.download(counters.prims, prims.data(), n);
    r.bad = be.read(bad.data());
    const std::uint32_t over = be.read(overflow.data());
    std::vector<std::uint32_t> list(over);
    be.download(list.data(), overflow.data() + 1, over);
    r.overflowed.assign(list.begin(), list.end());
    return r;
  }
};

template <class Out, class Launch>
DeviceReport run_query(const Bvh& bvh, const pipeline::TriangleSource& mesh, std::size_t count, Out* out,
                       const QueryCounters& counters, Launch&& launch) {
  require_query_device();
  const std::uint32_t n = checked_queries(count);
  const QueryStream stream;  // first: outlives the backend and every buffer
  Backend be(stream.get(), default_memory_resource());
  const DeviceScene scene = upload_scene(be, bvh, mesh);
  DeviceOutputs outputs(be, n, counters);
  Buffer<Out> answers = be.alloc<Out>(n);
  if (n > 0) launch(be, scene, n, answers.data(), outputs.view);
  be.download(out, answers.data(), n);
  return outputs.download(be, n, counters);
}

template <class Src>
struct DeviceSource;

template <>
struct DeviceSource<pipeline::TriangleSource> {
  Buffer<float> vertices;
  Buffer<std::uint32_t> indices;
  pipeline::TriangleSource src{};
  DeviceSource(Backend& be, const pipeline::TriangleSource& m) {
    vertices = to_device(be, m.vertices, 3 * static_cast<std::size_t>(m.num_vertices));
    if (m.indices) indices = to_device(be, m.indices, 3 * static_cast<std::size_t>(m.count));
    src = {vertices.data(), m.num_vertices, m.indices ? indices.data() : nullptr, m.count};
  }
};

template <>
struct DeviceSource<pipeline::BoxSource> {
  Buffer<float> lo, hi;
  pipeline::BoxSource src{};
  DeviceSource(Backend& be, const pipeline::BoxSource& b) {
    lo = to_device(be, b.lo, 3 * static_cast<std::size_t>(b.count));
    hi = to_device(be, b.hi, 3 * static_cast<std::size_t>(b.count));
    src = {lo.data(), hi.data(), b.count};
  }
};

template <class Src>
std::uint32_t refit_any_on_device(Bvh& bvh, const Src& host_src) {
  require_query_device();
  const auto n = static_cast<std::uint32_t>(bvh.nodes.size());
  const QueryStream stream;
  Backend be(stream.get(), default_memory_resource());
  Buffer<Node> nodes = to_device(be, bvh.nodes.data(), n);
  const Buffer<std::uint32_t> order = to_device(be, bvh.prim_order.data(), bvh.prim_order.size());
  const DeviceSource<Src> src(be, host_src);
  Buffer<std::uint32_t> parent = be.alloc<std::uint32_t>(n);
  Buffer<std::uint32_t> arrived = be.alloc<std::uint32_t>(n);
  Buffer<std::uint32_t> bad = be.alloc<std::uint32_t>(1);
  HLBVH_CUDA_CHECK(cudaMemsetAsync(arrived.data(), 0, n * sizeof(std::uint32_t), be.stream()));
  HLBVH_CUDA_CHECK(cudaMemsetAsync(bad.data(), 0xff, sizeof(std::uint32_t), be.stream()));
  const unsigned blocks = query_kernels::blocks_for(n, 256);
  query_kernels::parents<<<blocks, 256, 0, be.stream()>>>(nodes.data(), n, parent.data());
  check_launch("refit parents");
  query_kernels::refit_up<<<blocks, 256, 0, be.stream()>>>(nodes.data(), n, order.data(), src.src, parent.data(),
                                                           arrived.data(), bad.data());
  check_launch("refit_up");
  const std::uint32_t first_bad = be.read(bad.data());
  if (first_bad == query::kNone) be.download(bvh.nodes.data(), nodes.data(), n);
  return first_bad;
}

}  // namespace

DeviceReport intersect_on_device(const Bvh& bvh, const pipeline::TriangleSource& mesh, const Ray* rays,
                                 std::size_t count, RayHit* out, QueryCounters counters) {
  return run_query(
      bvh, mesh, count, out, counters,
      [&](Backend& be, const DeviceScene& s, std::uint32_t n, RayHit* d_out, const query_kernels::Outputs& o) {
        const Buffer<Ray> d_rays = to_device(be, rays, n);
        query_kernels::closest_hits<<<query_kernels::blocks_for(n, query_kernels::kQueryBlock),
                                      query_kernels::kQueryBlock, 0, be.stream()>>>(s.nodes.data(), s.order.data(),
                                                                                    s.mesh, d_rays.data(), n, d_out, o);
        check_launch("closest_hits");
        be.synchronize();  // before d_rays is freed
      });
}

DeviceReport occluded_on_device(const Bvh& bvh, const pipeline::TriangleSource& mesh, const Ray* rays,
                                std::size_t count, std::uint8_t* out, QueryCounters counters) {
  return run_query(
      bvh, mesh, count, out, counters,
      [&](Backend& be, const DeviceScene& s, std::uint32_t n, std::uint8_t* d_out, const query_kernels::Outputs& o) {
        const Buffer<Ray> d_rays = to_device(be, rays, n);
        query_kernels::any_hits<<<query_kernels::blocks_for(n, query_kernels::kQueryBlock), query_kernels::kQueryBlock,
                                  0, be.stream()>>>(s.nodes.data(), s.order.data(), s.mesh, d_rays.data(), n, d_out, o);
        check_launch("any_hits");
        be.synchronize();
      });
}

DeviceReport closest_points_on_device(const Bvh& bvh, const pipeline::TriangleSource& mesh, const float* points,
                                      std::size_t count, float max_distance, ClosestPoint* out,
                                      QueryCounters counters) {
  return run_query(
      bvh, mesh, count, out, counters,
      [&](Backend& be, const DeviceScene& s, std::uint32_t n, ClosestPoint* d_out, const query_kernels::Outputs& o) {
        const Buffer<float> d_points = to_device(be, points, 3 * static_cast<std::size_t>(n));
        query_kernels::closest_points<<<query_kernels::blocks_for(n, query_kernels::kQueryBlock),
                                        query_kernels::kQueryBlock, 0, be.stream()>>>(
            s.nodes.data(), s.order.data(), s.mesh, d_points.data(), n, max_distance, d_out, o);
        check_launch("closest_points");
        be.synchronize();
      });
}

std::uint32_t refit_on_device(Bvh& bvh, const pipeline::TriangleSource& mesh) { return refit_any_on_device(bvh, mesh); }

std::uint32_t refit_on_device(Bvh& bvh, const pipeline::BoxSource& boxes) { return refit_any_on_device(bvh, boxes); }

}  // namespace hlbvh::cuda
