// The CUDA backend: the parallel primitives the pipeline stages are written against
// (src/backend/cpu/cpu_backend.hpp is the same interface on the host), as CUDA kernels on one
// stream. The stages are shared; only these primitives differ.
//
// Device lambdas: the stages pass `__host__ __device__` lambdas that capture raw device
// pointers and small by-value views; every primitive launches a kernel template over them.
// All CUDA calls are checked and turn into hlbvh::Error (hlbvh::OutOfMemory for allocations).
#pragma once

#include <cuda_runtime.h>

#include <cub/device/device_radix_sort.cuh>
#include <cub/device/device_scan.cuh>

#include <algorithm>
#include <climits>
#include <cstddef>
#include <cstdint>
#include <string>
#include <type_traits>
#include <utility>

#include "core/emit.hpp"
#include "core/sweep_box.hpp"
#include "hlbvh/cuda.hpp"
#include "hlbvh/errors.hpp"

namespace hlbvh::cuda {

// ---------------------------------------------------------------------------------------------
// Errors

/// Throws hlbvh::Error for `e`, or hlbvh::OutOfMemory when the device ran out of memory (an
/// allocation, or a launch that could not reserve its threads' local memory).
[[noreturn]] inline void throw_cuda_error(cudaError_t e, const std::string& what) {
  const std::string text = what + ": " + cudaGetErrorName(e) + ": " + cudaGetErrorString(e);
  if (e == cudaErrorMemoryAllocation) throw OutOfMemory("out of device memory: " + text);
  throw Error(text);
}

/// Throws (throw_cuda_error) naming the failed call, unless `e` is cudaSuccess. Clears the
/// error so a non-sticky failure does not resurface in a later unrelated check.
inline void check(cudaError_t e, const char* call) {
  if (e == cudaSuccess) return;
  (void)cudaGetLastError();
  throw_cuda_error(e, std::string("CUDA error in ") + call);
}

#define HLBVH_CUDA_CHECK(call) ::hlbvh::cuda::check((call), #call)

/// After a kernel launch: a launch failure (bad configuration, too many resources) names the kernel.
inline void check_launch(const char* kernel) {
  const cudaError_t e = cudaGetLastError();
  if (e != cudaSuccess) throw_cuda_error(e, std::string("CUDA error launching ") + kernel);
}

// ---------------------------------------------------------------------------------------------
// Memory

/// The allocator of one build: a MemoryResource on one stream, with the bytes held counted.
struct DeviceMemory {
  MemoryResource* resource = nullptr;
  cudaStream_t stream = nullptr;
  std::size_t current = 0;
  std::size_t peak = 0;

  void* allocate(std::size_t bytes) {
    void* p = resource->allocate(bytes, static_cast<void*>(stream));
    if (!p)
      throw OutOfMemory("out of device memory: allocating " + std::to_string(bytes) + " bytes with " +
                        std::to_string(current) + " bytes already held by this build");
    current += bytes;
    peak = std::max(peak, current);
    return p;
  }
  void deallocate(void* p, std::size_t bytes) noexcept {
    resource->deallocate(p, bytes, static_cast<void*>(stream));
    current -= bytes;
  }
};

/// An uninitialised device array of trivially copyable T, freed (stream-ordered) when destroyed.
template <class T>
class Buffer {
  static_assert(std::is_trivially_copyable_v<T>, "device buffers hold trivially copyable types");

 public:
  Buffer() = default;
  Buffer(std::size_t n, DeviceMemory* mem) : mem_(mem) {
    if (n == 0) return;
    if (n > static_cast<std::size_t>(-1) / sizeof(T)) throw OutOfMemory("device allocation size overflows");
    p_ = static_cast<T*>(mem->allocate(n * sizeof(T)));
    n_ = n;
  }
  Buffer(const Buffer&) = delete;
  Buffer& operator=(const Buffer&) = delete;
  Buffer(Buffer&& o) noexcept { swap(o); }
  Buffer& operator=(Buffer&& o) noexcept {
    Buffer tmp(std::move(o));
    swap(tmp);
    return *this;
  }
  ~Buffer() { reset(); }

  void reset() noexcept {
    if (p_) mem_->deallocate(p_, n_ * sizeof(T));
    p_ = nullptr;
    n_ = 0;
  }
  /// Gives up ownership: the caller frees the memory through the same resource (the bytes stay
  /// in the build's peak, they leave its current count).
  T* release() noexcept {
    T* p = p_;
    if (p_) mem_->current -= n_ * sizeof(T);
    p_ = nullptr;
    n_ = 0;
    return p;
  }
  void swap(Buffer& o) noexcept {
    std::swap(p_, o.p_);
    std::swap(n_, o.n_);
    std::swap(mem_, o.mem_);
  }
  [[nodiscard]] T* data() const { return p_; }
  [[nodiscard]] std::size_t size() const { return n_; }

 private:
  T* p_ = nullptr;
  std::size_t n_ = 0;
  DeviceMemory* mem_ = nullptr;
};

// ---------------------------------------------------------------------------------------------
// Kernels

namespace kernels {

inline constexpr unsigned kBlock = 256;
inline constexpr unsigned kFullMask = 0xffffffffu;

/// f(i) for i in [0, n), grid-stride.
template <class F>
__global__ void __launch_bounds__(kBlock) for_each(std::uint32_t n, F f) {
  const std::uint64_t stride = static_cast<std::uint64_t>(gridDim.x) * blockDim.x;
  for (std::uint64_t i = static_cast<std::uint64_t>(blockIdx.x) * blockDim.x + threadIdx.x; i < n; i += stride)
    f(static_cast<std::uint32_t>(i));
}

/// One partial per block: op over map(i) of the block's grid-stride share, then a tree in
/// shared memory. op is associative and commutative with an order-independent result (min,
/// max, integer sums), so the partition does not change the bits.
template <class T, class Map, class Op>
__global__ void __launch_bounds__(kBlock) reduce(std::uint32_t n, T identity, Map map, Op op, T* partial) {
  __shared__ alignas(alignof(T)) unsigned char raw[kBlock * sizeof(T)];
  T* sh = reinterpret_cast<T*>(raw);
  T acc = identity;
  const std::uint64_t stride = static_cast<std::uint64_t>(gridDim.x) * blockDim.x;
  for (std::uint64_t i = static_cast<std::uint64_t>(blockIdx.x) * blockDim.x + threadIdx.x; i < n; i += stride)
    acc = op(acc, map(static_cast<std::uint32_t>(i)));
  sh[threadIdx.x] = acc;
  __syncthreads();
  for (unsigned s = kBlock / 2; s > 0; s >>= 1) {
    if (threadIdx.x < s) {
      const T r = op(sh[threadIdx.x], sh[threadIdx.x + s]);
      sh[threadIdx.x] = r;
    }
    __syncthreads();
  }
  if (threadIdx.x == 0) partial[blockIdx.x] = sh[0];
}

/// The map of the second reduction pass: the partials themselves.
template <class T>
struct ReadArray {
  const T* p;
  __host__ __device__ T operator()(std::uint32_t i) const { return p[i]; }
};

template <class T>
struct FillOp {
  T* p;
  T v;
  __host__ __device__ void operator()(std::uint32_t i) const { p[i] = v; }
};

struct IotaOp {
  std::uint32_t* p;
  __host__ __device__ void operator()(std::uint32_t i) const { p[i] = i; }
};

/// Stores one value (passed as a kernel parameter, so the host need not wait for the copy).
template <class T>
__global__ void store(T* p, T v) {
  *p = v;
}

/// The total of an exclusive scan: last input plus last output.
__global__ inline void scan_total(const std::uint32_t* in_last, const std::uint32_t* out_last, std::uint32_t* total) {
  *total = *in_last + *out_last;
}

/// The work-queue push of the seed ("Option 3"): each task emits at most K tasks; a warp finds
/// each lane's offset by an inclusive scan of the counts (shuffles), one lane takes room for the
/// whole warp with ONE atomicAdd on the queue counter, the base is broadcast, every lane writes
/// its tasks. The loop bound depends on the block only and blocks have 256 threads, so every
/// lane of every warp runs every iteration (lanes past n emit nothing): the full mask is exact.
template <class Task, int K, class F>
__global__ void __launch_bounds__(kBlock) push_queue(std::uint32_t n, F f, Task* out, std::uint32_t* counter) {
  const unsigned lane = threadIdx.x & 31u;
  const std::uint64_t stride = static_cast<std::uint64_t>(gridDim.x) * blockDim.x;
  for (std::uint64_t base = static_cast<std::uint64_t>(blockIdx.x) * blockDim.x; base < n; base += stride) {
    const std::uint64_t i = base + threadIdx.x;
    core::Emit<Task, K> em;
    if (i < n) em = f(static_cast<std::uint32_t>(i));
    const std::uint32_t count = em.count;
    std::uint32_t incl = count;
#pragma unroll
    for (unsigned d = 1; d < 32; d <<= 1) {
      const std::uint32_t up = __shfl_up_sync(kFullMask, incl, d);
      if (lane >= d) incl += up;
    }
    const std::uint32_t warp_total = __shfl_sync(kFullMask, incl, 31);
    std::uint32_t warp_base = 0;
    if (lane == 31 && warp_total != 0) warp_base = atomicAdd(counter, warp_total);
    warp_base = __shfl_sync(kFullMask, warp_base, 31);
    const std::uint32_t offset = warp_base + (incl - count);
    for (std::uint32_t j = 0; j < count; ++j) out[offset + j] = em.items[j];
  }
}

/// select_indices' passes: a flag per index, then each selected index at its rank.
template <class Pred>
struct FlagSelected {
  Pred pred;
  std::uint32_t* flags;
  __device__ void operator()(std::uint32_t i) const { flags[i] = pred(i) ? 1u : 0u; }
};
struct PlaceSelected {
  const std::uint32_t* flags;
  const std::uint32_t* rank;
  std::uint32_t* out;
  __device__ void operator()(std::uint32_t i) const {
    if (flags[i]) out[rank[i]] = i;
  }
};

}  // namespace kernels

// ---------------------------------------------------------------------------------------------
// The backend

class Backend {
 public:
  template <class T>
  using Buffer = cuda::Buffer<T>;
  /// Box arithmetic of the stages: plain floats (the same type in the host and device passes).
  using Sweep = core::ScalarSweep;

  /// Clusters per work item when the top level bins large tasks: one, each merged into its
  /// task's bins with integer atomics (the seed's per-cluster binning).
  static constexpr std::uint32_t kTopChunk = 1;
  /// One primitive per thread in the prepare pass (the CPU's grain is unused).
  static constexpr std::uint32_t kPrepareChunk = 1;
  static constexpr std::uint32_t kPrepareGrain = 0;
  static constexpr const char* kName = "cuda";
  /// No depth-first blocks: bottom tasks go breadth-first to kSerialBottomTask primitives.
  static constexpr std::uint32_t kBottomBlock = 0;
  /// No depth-first top tasks either: the level passes go down to kSmallTopTask clusters.
  static constexpr std::uint32_t kTopBlockMax = 0;

  /// Work goes to `stream` (nullptr: the legacy default stream), memory comes from `resource`.
  Backend(cudaStream_t stream, MemoryResource* resource) : stream_(stream) {
    memory_.resource = resource;
    memory_.stream = stream;
    int device = 0;
    HLBVH_CUDA_CHECK(cudaGetDevice(&device));
    HLBVH_CUDA_CHECK(cudaDeviceGetAttribute(&sms_, cudaDevAttrMultiProcessorCount, device));
    if (sms_ < 1) sms_ = 1;
    scratch_ = alloc<std::uint32_t>(kScratchWords);
  }
  Backend(const Backend&) = delete;
  Backend& operator=(const Backend&) = delete;

  template <class T>
  [[nodiscard]] Buffer<T> alloc(std::size_t n) {
    return Buffer<T>(n, &memory_);
  }

  /// Runs f(i) for i in [0, n) on the device. `grain` is the CPU backend's hint (items per
  /// task); one thread per item here.
  template <class F>
  void for_each(std::uint32_t n, F f, std::uint32_t /*grain*/ = 0) {
    if (n == 0) return;
    kernels::for_each<<<grid(n, kForEachBlocksPerSm), kernels::kBlock, 0, stream_>>>(n, f);
    check_launch("for_each");
  }

  /// Reduction of map(i) over [0, n) with op (order-independent: min, max, integer sums).
  /// One partial per block, then one block over the partials, then one read. map(i) runs exactly
  /// once per i, so it may also write (prepare fuses its box pass into its reduction). `grain`
  /// is the CPU backend's hint, unused here.
  template <class T, class Map, class Op>
  [[nodiscard]] T reduce(std::uint32_t n, T identity, Map map, Op op, std::uint32_t /*grain*/ = 0) {
    static_assert(std::is_trivially_copyable_v<T>, "reduce needs a trivially copyable type");
    if (n == 0) return identity;
    const std::uint32_t blocks = grid(n, kReduceBlocksPerSm);
    auto partial = alloc<T>(static_cast<std::size_t>(blocks) + 1);
    kernels::reduce<<<blocks, kernels::kBlock, 0, stream_>>>(n, identity, map, op, partial.data());
    check_launch("reduce");
    if (blocks == 1) return read(partial.data());
    kernels::reduce<<<1, kernels::kBlock, 0, stream_>>>(blocks, identity, kernels::ReadArray<T>{partial.data()}, op,
                                                        partial.data() + blocks);
    check_launch("reduce (partials)");
    return read(partial.data() + blocks);
  }

  /// out[i] = sum of in[0..i); returns the total. `in` and `out` must not overlap.
  std::uint32_t exclusive_scan(const std::uint32_t* in, std::uint32_t* out, std::uint32_t n) {
    if (n == 0) return 0;
    const int items = checked_items(n);
    std::size_t temp_bytes = 0;
    HLBVH_CUDA_CHECK(cub::DeviceScan::ExclusiveSum(nullptr, temp_bytes, in, out, items, stream_));
    auto temp = alloc<unsigned char>(std::max<std::size_t>(temp_bytes, 1));
    HLBVH_CUDA_CHECK(cub::DeviceScan::ExclusiveSum(temp.data(), temp_bytes, in, out, items, stream_));
    std::uint32_t* total = scratch_.data() + kScanTotalWord;
    kernels::scan_total<<<1, 1, 0, stream_>>>(in + (n - 1), out + (n - 1), total);
    check_launch("scan_total");
    return read(total);
  }

  /// Stream compaction of indices: every i in [0, n) with pred(i), in increasing order, to out;
  /// returns how many (out has room for them all). The seed's compaction: flags, a scan, a
  /// scatter.
  template <class Pred>
  std::uint32_t select_indices(std::uint32_t n, Pred pred, std::uint32_t* out) {
    if (n == 0) return 0;
    auto flags = alloc<std::uint32_t>(n);
    auto rank = alloc<std::uint32_t>(n);
    for_each(n, kernels::FlagSelected<Pred>{pred, flags.data()});
    const std::uint32_t count = exclusive_scan(flags.data(), rank.data(), n);
    for_each(n, kernels::PlaceSelected{flags.data(), rank.data(), out});
    return count;
  }

  /// Sorts `codes` stably by their bits below end_bit (LSD radix sort): `codes` then holds the
  /// sorted codes and order[k] the index the k-th came from. Either may have been swapped for
  /// the sort's other buffer: no copy back after an odd number of passes.
  template <class Key>
  void sort_codes(Buffer<Key>& codes, Buffer<std::uint32_t>& order, std::uint32_t n, int end_bit) {
    if (n == 0) return;
    const int items = checked_items(n);
    std::uint32_t* ids = order.data();
    for_each(n, kernels::IotaOp{ids});
    if (n == 1) return;
    auto codes_alt = alloc<Key>(n);
    auto order_alt = alloc<std::uint32_t>(n);
    std::size_t temp_bytes = 0;
    {
      cub::DoubleBuffer<Key> k(codes.data(), codes_alt.data());
      cub::DoubleBuffer<std::uint32_t> v(ids, order_alt.data());
      HLBVH_CUDA_CHECK(cub::DeviceRadixSort::SortPairs(nullptr, temp_bytes, k, v, items, 0, end_bit, stream_));
    }
    auto temp = alloc<unsigned char>(std::max<std::size_t>(temp_bytes, 1));
    cub::DoubleBuffer<Key> k(codes.data(), codes_alt.data());
    cub::DoubleBuffer<std::uint32_t> v(ids, order_alt.data());
    HLBVH_CUDA_CHECK(cub::DeviceRadixSort::SortPairs(temp.data(), temp_bytes, k, v, items, 0, end_bit, stream_));
    if (k.Current() != codes.data()) codes.swap(codes_alt);
    if (v.Current() != ids) order.swap(order_alt);
  }

  /// The work-queue push (kernels::push_queue): appends what f(i) emits for i in [0, n) to
  /// `out` and returns how many tasks were appended: the one value the host reads per level.
  /// The order of the queue depends on timing; nothing downstream depends on that order.
  template <class Task, int K, class F>
  std::uint32_t push_queue(std::uint32_t n, F f, Task* out, std::uint32_t /*grain: a CPU hint*/ = 0) {
    static_assert(K >= 1, "a task emits at least one slot");
    if (n == 0) return 0;
    std::uint32_t* counter = scratch_.data() + kQueueCounterWord;
    HLBVH_CUDA_CHECK(cudaMemsetAsync(counter, 0, sizeof(std::uint32_t), stream_));
    kernels::push_queue<Task, K><<<grid(n, kForEachBlocksPerSm), kernels::kBlock, 0, stream_>>>(n, f, out, counter);
    check_launch("push_queue");
    return read(counter);
  }

  /// Reads one value from device memory (waits for the stream).
  template <class T>
  [[nodiscard]] T read(const T* p) {
    T v{};
    HLBVH_CUDA_CHECK(cudaMemcpyAsync(&v, p, sizeof(T), cudaMemcpyDeviceToHost, stream_));
    HLBVH_CUDA_CHECK(cudaStreamSynchronize(stream_));
    return v;
  }
  /// Writes one value to device memory, in stream order (no wait).
  template <class T>
  void write(T* p, const T& v) {
    kernels::store<T><<<1, 1, 0, stream_>>>(p, v);
    check_launch("store");
  }
  template <class T>
  void fill(T* p, std::size_t n, const T& v) {
    if (n == 0) return;
    if (n > UINT32_MAX) throw Error("fill: too many elements");
    for_each(static_cast<std::uint32_t>(n), kernels::FillOp<T>{p, v});
  }
  /// Copies device data to the host (waits for the stream).
  template <class T>
  void download(T* host_dst, const T* src, std::size_t n) {
    if (n == 0) return;
    HLBVH_CUDA_CHECK(cudaMemcpyAsync(static_cast<void*>(host_dst), src, n * sizeof(T), cudaMemcpyDeviceToHost, stream_));
    HLBVH_CUDA_CHECK(cudaStreamSynchronize(stream_));
  }
  /// Copies host data to the device (stream-ordered; the host buffer may be reused on return).
  template <class T>
  void upload(T* dst, const T* host_src, std::size_t n) {
    if (n == 0) return;
    HLBVH_CUDA_CHECK(cudaMemcpyAsync(static_cast<void*>(dst), host_src, n * sizeof(T), cudaMemcpyHostToDevice, stream_));
  }
  void synchronize() { HLBVH_CUDA_CHECK(cudaStreamSynchronize(stream_)); }

  /// The most device bytes this backend's buffers held at once.
  [[nodiscard]] std::size_t peak_bytes() const { return memory_.peak; }
  [[nodiscard]] cudaStream_t stream() const { return stream_; }
  [[nodiscard]] MemoryResource* resource() const { return memory_.resource; }

 private:
  static constexpr std::uint32_t kForEachBlocksPerSm = 64;
  static constexpr std::uint32_t kReduceBlocksPerSm = 4;
  static constexpr std::size_t kScratchWords = 2;
  static constexpr std::size_t kQueueCounterWord = 0;
  static constexpr std::size_t kScanTotalWord = 1;

  /// Blocks for n items: one item per thread up to `per_sm` blocks per SM, grid-stride beyond.
  [[nodiscard]] std::uint32_t grid(std::uint32_t n, std::uint32_t per_sm) const {
    const std::uint64_t want = (static_cast<std::uint64_t>(n) + kernels::kBlock - 1) / kernels::kBlock;
    const std::uint64_t cap = static_cast<std::uint64_t>(sms_) * per_sm;
    return static_cast<std::uint32_t>(std::max<std::uint64_t>(1, std::min(want, cap)));
  }
  static int checked_items(std::uint32_t n) {
    if (n > static_cast<std::uint32_t>(INT_MAX)) throw Error("CUDA backend: too many items for one device call");
    return static_cast<int>(n);
  }

  // Declaration order matters: scratch_ is freed before memory_ goes away.
  DeviceMemory memory_;
  cudaStream_t stream_ = nullptr;
  int sms_ = 1;
  Buffer<std::uint32_t> scratch_;
};

}  // namespace hlbvh::cuda
