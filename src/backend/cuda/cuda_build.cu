// The CUDA backend's entry points: the host-memory build (called by hlbvh::build through
// cuda_entry.hpp), the device-resident API of include/hlbvh/cuda.hpp, the default device memory
// resource and hlbvh::cuda_available(). The one CUDA translation unit of the library: the
// pipeline stages (src/pipeline) are instantiated here on cuda::Backend, for 30- and 63-bit keys.
#include <cuda_runtime.h>

#include <chrono>
#include <cstdint>
#include <mutex>
#include <string>
#include <utility>
#include <vector>

#include "backend/cuda/cuda_backend.cuh"
#include "backend/cuda/cuda_entry.hpp"
#include "hlbvh/build.hpp"
#include "hlbvh/cuda.hpp"
#include "hlbvh/errors.hpp"
#include "pipeline/build_params.hpp"
#include "pipeline/run_pipeline.hpp"

namespace hlbvh {

namespace cuda {

namespace {

// ---------------------------------------------------------------------------------------------
// Device presence

struct DeviceStatus {
  bool usable = false;
  std::string why;  // when not usable
};

/// Why the current device cannot run this library's kernels (a compute capability that no
/// compiled architecture covers, e.g. a Turing card under an sm_80+ build), or "" when it can.
/// Without this, `auto` would pick the device and the build's first launch would fail.
std::string missing_kernel_image() {
  cudaFuncAttributes attr{};
  const cudaError_t e = cudaFuncGetAttributes(&attr, kernels::store<std::uint32_t>);
  if (e == cudaSuccess) return {};
  (void)cudaGetLastError();
  int device = 0, major = 0, minor = 0;
  if (cudaGetDevice(&device) == cudaSuccess) {
    (void)cudaDeviceGetAttribute(&major, cudaDevAttrComputeCapabilityMajor, device);
    (void)cudaDeviceGetAttribute(&minor, cudaDevAttrComputeCapabilityMinor, device);
  }
  (void)cudaGetLastError();
  return "device " + std::to_string(device) + " (compute capability " + std::to_string(major) + "." +
         std::to_string(minor) + ") has no kernel image in this build (" + cudaGetErrorName(e) +
         "; rebuild with its architecture in CMAKE_CUDA_ARCHITECTURES)";
}

const DeviceStatus& device_status() {
  static const DeviceStatus status = [] {
    DeviceStatus s;
    int count = 0;
    const cudaError_t e = cudaGetDeviceCount(&count);
    if (e == cudaErrorInsufficientDriver) {
      (void)cudaGetLastError();
      s.why = "no NVIDIA driver is loaded, or it is older than the CUDA " + std::to_string(CUDART_VERSION / 1000) +
              "." + std::to_string(CUDART_VERSION % 1000 / 10) + " runtime this library was built with";
    } else if (e == cudaErrorNoDevice) {
      (void)cudaGetLastError();
      s.why = "no CUDA device found";
    } else if (e != cudaSuccess) {
      (void)cudaGetLastError();
      s.why = std::string("cudaGetDeviceCount: ") + cudaGetErrorName(e) + ": " + cudaGetErrorString(e);
    } else if (count < 1) {
      s.why = "no CUDA device found";
    } else if (const std::string missing = missing_kernel_image(); !missing.empty()) {
      s.why = missing;
    } else {
      s.usable = true;
    }
    return s;
  }();
  return status;
}

void require_device() {
  const DeviceStatus& s = device_status();
  if (!s.usable) throw InvalidOption("backend cuda: no usable CUDA device (" + s.why + ")");
}

// ---------------------------------------------------------------------------------------------
// The default memory resource: one private stream-ordered pool per device, created on first use
// and kept for the process (its release threshold is unlimited, so memory freed by a build
// stays ready for the next one instead of going back to the driver at every synchronisation).

class DefaultResource final : public MemoryResource {
 public:
  void* allocate(std::size_t bytes, void* stream) override {
    int device = 0;
    HLBVH_CUDA_CHECK(cudaGetDevice(&device));
    const cudaMemPool_t pool = pool_for(device);
    void* p = nullptr;
    const cudaError_t e = pool ? cudaMallocFromPoolAsync(&p, bytes, pool, static_cast<cudaStream_t>(stream))
                               : cudaMalloc(&p, bytes);
    if (e == cudaErrorMemoryAllocation) {
      (void)cudaGetLastError();
      return nullptr;
    }
    check(e, pool ? "cudaMallocFromPoolAsync" : "cudaMalloc");
    return p;
  }

  void deallocate(void* p, std::size_t, void* stream) noexcept override {
    // The device the block came from, not the current one: a caller may have switched devices
    // before an owner of device memory (a DeviceBvh) dies.
    int device = 0;
    bool pooled = true;
    cudaPointerAttributes attr{};
    bool known = cudaPointerGetAttributes(&attr, p) == cudaSuccess && attr.type == cudaMemoryTypeDevice;
    if (known) {
      device = attr.device;
    } else {
      (void)cudaGetLastError();
      known = cudaGetDevice(&device) == cudaSuccess;
    }
    if (known) {
      std::lock_guard<std::mutex> lock(mutex_);
      pooled = device < static_cast<int>(devices_.size()) && devices_[device].pool != nullptr;
    }
    const cudaError_t e = pooled ? cudaFreeAsync(p, static_cast<cudaStream_t>(stream)) : cudaFree(p);
    if (e != cudaSuccess) (void)cudaGetLastError();  // a destructor cannot report it
  }

  void trim() {
    std::lock_guard<std::mutex> lock(mutex_);
    for (const PerDevice& d : devices_) {
      if (d.pool) (void)cudaMemPoolTrimTo(d.pool, 0);
    }
    (void)cudaGetLastError();
  }

 private:
  struct PerDevice {
    bool initialised = false;
    cudaMemPool_t pool = nullptr;  // null: no memory pools on this device, use cudaMalloc
  };

  cudaMemPool_t pool_for(int device) {
    std::lock_guard<std::mutex> lock(mutex_);
    if (device >= static_cast<int>(devices_.size())) devices_.resize(static_cast<std::size_t>(device) + 1);
    PerDevice& d = devices_[static_cast<std::size_t>(device)];
    if (d.initialised) return d.pool;
    int supported = 0;
    HLBVH_CUDA_CHECK(cudaDeviceGetAttribute(&supported, cudaDevAttrMemoryPoolsSupported, device));
    if (supported) {
      cudaMemPoolProps props = {};
      props.allocType = cudaMemAllocationTypePinned;
      props.handleTypes = cudaMemHandleTypeNone;
      props.location.type = cudaMemLocationTypeDevice;
      props.location.id = device;
      cudaMemPool_t pool = nullptr;
      HLBVH_CUDA_CHECK(cudaMemPoolCreate(&pool, &props));
      std::uint64_t keep_all = UINT64_MAX;
      HLBVH_CUDA_CHECK(cudaMemPoolSetAttribute(pool, cudaMemPoolAttrReleaseThreshold, &keep_all));
      d.pool = pool;
    }
    d.initialised = true;
    return d.pool;
  }

  std::mutex mutex_;
  std::vector<PerDevice> devices_;
};

DefaultResource& default_resource() {
  // Never destroyed: the pools live as long as the CUDA context, past static destruction.
  static DefaultResource* r = new DefaultResource;
  return *r;
}

// ---------------------------------------------------------------------------------------------
// Building

using Clock = std::chrono::steady_clock;

double ms_since(Clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}

/// A non-blocking stream owned by one host-memory build.
class OwnedStream {
 public:
  OwnedStream() { HLBVH_CUDA_CHECK(cudaStreamCreateWithFlags(&s_, cudaStreamNonBlocking)); }
  OwnedStream(const OwnedStream&) = delete;
  OwnedStream& operator=(const OwnedStream&) = delete;
  ~OwnedStream() {
    if (s_ && cudaStreamDestroy(s_) != cudaSuccess) (void)cudaGetLastError();
  }
  [[nodiscard]] cudaStream_t get() const { return s_; }

 private:
  cudaStream_t s_ = nullptr;
};

/// What a device build leaves: the pipeline's outcome and the output in device memory.
struct DeviceOutcome {
  pipeline::PipelineOutcome r;
  Buffer<Node> nodes;
  Buffer<std::uint32_t> prims;
  std::uint32_t node_count = 0;
};

template <class Key, class Src>
DeviceOutcome run_keyed(Backend& be, const Src& src, const Options& options) {
  DeviceOutcome out;
  pipeline::BuildState<Backend, Key> state;
  out.r = pipeline::run_pipeline(be, src, pipeline::build_params(options), state);
  if (out.r.bad_index_primitive == core::kInvalid && out.r.valid > 0) {
    out.nodes = std::move(state.out_nodes);
    out.prims = std::move(state.out_prims);
    out.node_count = state.out_node_count;
  }
  return out;  // the rest of the state is freed here
}

/// The CPU backend's message, with the three indices copied from the device.
[[noreturn]] void throw_index_error(Backend& be, const pipeline::TriangleSource& src, std::uint32_t tri) {
  std::uint32_t idx[3] = {0, 0, 0};
  be.download(idx, src.indices + 3 * static_cast<std::size_t>(tri), 3);
  pipeline::throw_index_error(tri, idx, src.num_vertices);
}
[[noreturn]] void throw_index_error(Backend&, const pipeline::BoxSource& src, std::uint32_t i) {
  pipeline::throw_index_error(src, i);
}

/// Runs the pipeline over a source whose arrays are device memory.
template <class Src>
DeviceOutcome run_on_device(Backend& be, const Src& device_src, const Options& options) {
  DeviceOutcome out = options.morton_bits == 63 ? run_keyed<std::uint64_t>(be, device_src, options)
                                                : run_keyed<std::uint32_t>(be, device_src, options);
  if (out.r.bad_index_primitive != core::kInvalid) throw_index_error(be, device_src, out.r.bad_index_primitive);
  return out;
}

/// Device copies of a host source's arrays, and the source that points at them.
struct UploadedTriangles {
  Buffer<float> vertices;
  Buffer<std::uint32_t> indices;
  pipeline::TriangleSource src{};
};
UploadedTriangles upload(Backend& be, const pipeline::TriangleSource& host) {
  UploadedTriangles u;
  const std::size_t nv = 3 * static_cast<std::size_t>(host.num_vertices);
  u.vertices = be.alloc<float>(nv);
  be.upload(u.vertices.data(), host.vertices, nv);
  if (host.indices) {
    const std::size_t ni = 3 * static_cast<std::size_t>(host.count);
    u.indices = be.alloc<std::uint32_t>(ni);
    be.upload(u.indices.data(), host.indices, ni);
  }
  u.src = pipeline::TriangleSource{u.vertices.data(), host.num_vertices, host.indices ? u.indices.data() : nullptr,
                                   host.count};
  return u;
}

struct UploadedBoxes {
  Buffer<float> lo, hi;
  pipeline::BoxSource src{};
};
UploadedBoxes upload(Backend& be, const pipeline::BoxSource& host) {
  UploadedBoxes u;
  const std::size_t n = 3 * static_cast<std::size_t>(host.count);
  u.lo = be.alloc<float>(n);
  u.hi = be.alloc<float>(n);
  be.upload(u.lo.data(), host.lo, n);
  be.upload(u.hi.data(), host.hi, n);
  u.src = pipeline::BoxSource{u.lo.data(), u.hi.data(), host.count};
  return u;
}

template <class Src>
Bvh build_from_host_any(const Src& host_src, const Options& options) {
  require_device();
  const OwnedStream stream;  // declared first: outlives the backend and every buffer
  Backend be(stream.get(), &default_resource());

  const auto t0 = Clock::now();
  auto uploaded = upload(be, host_src);
  be.synchronize();
  const double upload_ms = ms_since(t0);

  DeviceOutcome out = run_on_device(be, uploaded.src, options);

  const auto t1 = Clock::now();
  Bvh bvh;
  bvh.max_leaf_size = static_cast<std::uint32_t>(options.max_leaf_size);
  bvh.input_primitives = host_src.count;
  if (out.r.valid > 0) {
    bvh.nodes.resize(out.node_count);
    bvh.prim_order.resize(out.r.valid);
    be.download(bvh.nodes.data(), out.nodes.data(), out.node_count);
    be.download(bvh.prim_order.data(), out.prims.data(), out.r.valid);
  }
  const double download_ms = ms_since(t1);

  // The copies are part of a build from host memory: they are stages of their own.
  out.r.stages_ms.insert(out.r.stages_ms.begin(), {"upload", upload_ms});
  out.r.stages_ms.emplace_back("download", download_ms);
  pipeline::fill_stats(bvh.stats, out.r, host_src.count, Backend::kName, be.peak_bytes());
  return bvh;
}

/// Rejects a host pointer that the device cannot dereference (a kernel would fault and take the
/// whole CUDA context down with it). Devices that read pageable memory (HMM, ATS) accept any.
void check_device_pointer(const void* p, const char* what) {
  if (!p) return;
  int device = 0;
  HLBVH_CUDA_CHECK(cudaGetDevice(&device));
  int pageable = 0;
  HLBVH_CUDA_CHECK(cudaDeviceGetAttribute(&pageable, cudaDevAttrPageableMemoryAccess, device));
  cudaPointerAttributes attr = {};
  const cudaError_t e = cudaPointerGetAttributes(&attr, p);
  if (e != cudaSuccess) {
    (void)cudaGetLastError();
    if (pageable) return;  // the device reads any host memory
    throw InvalidInput(std::string("build_device: cannot tell where ") + what + " points (" + cudaGetErrorName(e) + ")");
  }
  // Another GPU's memory: a kernel reading it without peer access faults, and the fault would
  // poison the whole context instead of failing this call.
  if (attr.type == cudaMemoryTypeDevice && attr.device != device)
    throw InvalidInput(std::string("build_device: ") + what + " is memory of CUDA device " +
                       std::to_string(attr.device) + ", but the build runs on device " + std::to_string(device) +
                       " (make that device current, or copy the data to this one)");
  if (attr.type == cudaMemoryTypeUnregistered && !pageable)
    throw InvalidInput(std::string("build_device: ") + what +
                       " is host memory that the device cannot read (pass device pointers, or use hlbvh::build)");
}

template <class Src>
DeviceBvh build_device_any(const Src& src, const Options& options, const DeviceContext& ctx);

}  // namespace

// ---------------------------------------------------------------------------------------------
// DeviceBvh

namespace detail {
struct DeviceBvhAccess {
  static DeviceBvh make(DeviceOutcome& out, const Options& options, std::size_t input, Backend& be,
                        void* stream) {
    DeviceBvh d;
    d.max_leaf_size_ = static_cast<std::uint32_t>(options.max_leaf_size);
    d.input_primitives_ = input;
    d.memory_ = be.resource();
    d.stream_ = stream;
    pipeline::fill_stats(d.stats_, out.r, input, Backend::kName, be.peak_bytes());
    if (out.r.valid > 0) {
      d.node_count_ = out.node_count;
      d.prim_count_ = out.r.valid;
      d.nodes_ = out.nodes.release();
      d.prims_ = out.prims.release();
    }
    return d;
  }
};
}  // namespace detail

Bvh DeviceBvh::download() const {
  Bvh bvh;
  bvh.max_leaf_size = max_leaf_size_;
  bvh.input_primitives = input_primitives_;
  bvh.stats = stats_;
  if (empty()) return bvh;  // no CUDA call: works without a device
  bvh.nodes.resize(node_count_);
  bvh.prim_order.resize(prim_count_);
  const auto stream = static_cast<cudaStream_t>(stream_);
  if (node_count_)
    HLBVH_CUDA_CHECK(cudaMemcpyAsync(bvh.nodes.data(), nodes_, node_count_ * sizeof(Node), cudaMemcpyDeviceToHost, stream));
  if (prim_count_)
    HLBVH_CUDA_CHECK(cudaMemcpyAsync(bvh.prim_order.data(), prims_, prim_count_ * sizeof(std::uint32_t),
                                     cudaMemcpyDeviceToHost, stream));
  HLBVH_CUDA_CHECK(cudaStreamSynchronize(stream));
  return bvh;
}

namespace {

template <class Src>
DeviceBvh build_device_any(const Src& src, const Options& options, const DeviceContext& ctx) {
  MemoryResource* memory = ctx.memory ? ctx.memory : &default_resource();
  Backend be(static_cast<cudaStream_t>(ctx.stream), memory);
  DeviceOutcome out = run_on_device(be, src, options);
  return detail::DeviceBvhAccess::make(out, options, src.count, be, ctx.stream);
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// Public entry points

MemoryResource* default_memory_resource() { return &default_resource(); }

void release_cached_memory() { default_resource().trim(); }

Bvh build_from_host(const pipeline::TriangleSource& src, const Options& options) {
  return build_from_host_any(src, options);
}

Bvh build_from_host(const pipeline::BoxSource& src, const Options& options) {
  return build_from_host_any(src, options);
}

DeviceBvh build_device(const TriangleMeshView& device_mesh, const Options& options, const DeviceContext& context) {
  check_options(options);
  const pipeline::TriangleSource src = pipeline::triangle_source(device_mesh);
  require_device();
  if (src.count > 0) {
    check_device_pointer(src.vertices, "the vertex pointer");
    check_device_pointer(src.indices, "the index pointer");
  }
  return build_device_any(src, options, context);
}

DeviceBvh build_device(const BoxesView& device_boxes, const Options& options, const DeviceContext& context) {
  check_options(options);
  const pipeline::BoxSource src = pipeline::box_source(device_boxes);
  require_device();
  if (src.count > 0) {
    check_device_pointer(src.lo, "the lo pointer");
    check_device_pointer(src.hi, "the hi pointer");
  }
  return build_device_any(src, options, context);
}

}  // namespace cuda

bool cuda_available() { return cuda::device_status().usable; }

}  // namespace hlbvh
#include "backend/cuda/cuda_queries.cuh"
