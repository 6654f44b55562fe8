// The CUDA backend's device-resident API: build from primitives that already live in GPU memory
// and keep the tree there. Includable without the CUDA headers: streams are passed as `void*`
// (a cudaStream_t) and device memory as plain pointers.
//
// `hlbvh::build(mesh, {.backend = Backend::cuda})` (include/hlbvh/build.hpp) is the host-memory
// entry: it copies the input to the device, builds, and copies the tree back. The functions
// here skip both copies. Both give the same bytes as the CPU backend.
//
// When the library is built without CUDA these functions exist but throw hlbvh::InvalidOption.
#pragma once

#include <cstddef>
#include <cstdint>

#include "hlbvh/bvh.hpp"
#include "hlbvh/input.hpp"
#include "hlbvh/node.hpp"
#include "hlbvh/options.hpp"

namespace hlbvh::cuda {

/// Where a build takes its device working memory (and the output of build_device) from.
///
/// Every buffer the build uses goes through `allocate`; the build counts the bytes it holds
/// (`BuildStats::peak_bytes`). Implementations must be usable from the host thread that runs the
/// build; one resource may serve several builds, also at the same time from different threads
/// when the implementation is thread-safe (the default resource is).
class MemoryResource {
 public:
  virtual ~MemoryResource() = default;

  /// Returns `bytes` (> 0) of device memory of the current device, aligned to at least 256
  /// bytes, usable by work queued on `stream` (a cudaStream_t; nullptr is the legacy default
  /// stream) after this call. Returns nullptr when no memory is left (the build then throws
  /// hlbvh::OutOfMemory); may also throw hlbvh::OutOfMemory itself.
  virtual void* allocate(std::size_t bytes, void* stream) = 0;

  /// Takes back memory from `allocate` (same size). Work already queued on `stream` may still
  /// use it: the release must be stream-ordered (cudaFreeAsync) or wait for that work
  /// (cudaFree synchronises). Must not throw.
  virtual void deallocate(void* p, std::size_t bytes, void* stream) noexcept = 0;
};

/// The resource used when none is given: stream-ordered allocation from a memory pool private
/// to hlbvh that keeps the memory freed by one build for the next (no cudaMalloc in the steady
/// state), or cudaMalloc / cudaFree on a device without memory pools. Thread-safe; never null.
[[nodiscard]] MemoryResource* default_memory_resource();

/// Returns the device memory that the default resource keeps cached between builds to the
/// driver (cudaMemPoolTrimTo). Memory still held by live DeviceBvh objects is not affected.
void release_cached_memory();

/// How a device build runs. The build uses the current CUDA device (cudaSetDevice).
struct DeviceContext {
  /// The cudaStream_t the build's work is queued on, as `void*`. nullptr: the legacy default
  /// stream, which orders the build after work on every blocking stream (the safe choice when
  /// the input was just written by other work). The build returns only when its work is done.
  void* stream = nullptr;
  /// Device memory for the build and its output; nullptr: default_memory_resource().
  /// It must outlive the DeviceBvh that the build returns.
  MemoryResource* memory = nullptr;
};

namespace detail {
struct DeviceBvhAccess;
}

/// A tree in device memory: the same nodes and primitive order as `hlbvh::Bvh`
/// (docs/FORMAT.md), owned, freed when the object is destroyed. Move-only.
///
/// The memory goes back to the build's MemoryResource, queued on the build's stream: keep
/// both alive while the object lives (or call reset() before destroying the stream), and
/// finish work that reads the tree on other streams before then.
class DeviceBvh {
 public:
  DeviceBvh() = default;
  DeviceBvh(const DeviceBvh&) = delete;
  DeviceBvh& operator=(const DeviceBvh&) = delete;
  DeviceBvh(DeviceBvh&& other) noexcept;
  DeviceBvh& operator=(DeviceBvh&& other) noexcept;
  ~DeviceBvh();

  /// Device pointer to `node_count()` nodes, depth-first with the root at 0; null when empty.
  [[nodiscard]] const Node* nodes() const { return nodes_; }
  [[nodiscard]] std::size_t node_count() const { return node_count_; }
  /// Device pointer to `prim_count()` input primitive indices, one per leaf slot.
  [[nodiscard]] const std::uint32_t* prim_order() const { return prims_; }
  [[nodiscard]] std::size_t prim_count() const { return prim_count_; }
  [[nodiscard]] std::uint32_t max_leaf_size() const { return max_leaf_size_; }
  [[nodiscard]] std::size_t input_primitives() const { return input_primitives_; }
  /// Statistics of the build (backend "cuda"; peak_bytes counts device memory, output included,
  /// input not).
  [[nodiscard]] const BuildStats& stats() const { return stats_; }
  [[nodiscard]] bool empty() const { return node_count_ == 0; }

  /// Copies the tree to the host (waits for the build's stream).
  [[nodiscard]] Bvh download() const;

  /// Frees the device memory now; the object becomes empty.
  void reset() noexcept;

 private:
  friend struct detail::DeviceBvhAccess;
  void swap(DeviceBvh& other) noexcept;

  Node* nodes_ = nullptr;
  std::uint32_t* prims_ = nullptr;
  std::size_t node_count_ = 0;
  std::size_t prim_count_ = 0;
  std::uint32_t max_leaf_size_ = 0;
  std::size_t input_primitives_ = 0;
  BuildStats stats_;
  MemoryResource* memory_ = nullptr;
  void* stream_ = nullptr;
};

/// Builds over triangles whose `vertices` and `indices` are DEVICE pointers (not copied; they
/// must stay valid and unchanged until the call returns). Same rules as hlbvh::build: NaN/Inf
/// triangles excluded, an index out of range throws InvalidInput naming the triangle.
/// `options.backend` and `options.threads` are ignored. Throws InvalidOption when no CUDA device
/// is usable, InvalidInput for a host pointer the device cannot read, OutOfMemory when the
/// resource runs out, Error for any other CUDA failure.
[[nodiscard]] DeviceBvh build_device(const TriangleMeshView& device_mesh, const Options& options = {},
                                     const DeviceContext& context = {});

/// Builds over boxes whose `lo` and `hi` are device pointers. Same rules as build_boxes.
[[nodiscard]] DeviceBvh build_device(const BoxesView& device_boxes, const Options& options = {},
                                     const DeviceContext& context = {});

}  // namespace hlbvh::cuda
