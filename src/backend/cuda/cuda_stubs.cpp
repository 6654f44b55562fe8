// The device-resident API of include/hlbvh/cuda.hpp in a library built without CUDA: it links,
// and every build throws InvalidOption. (cuda_available() is false: src/backend/cpu/cpu_build.cpp.)
#include <utility>

#include "hlbvh/cuda.hpp"
#include "hlbvh/errors.hpp"

namespace hlbvh::cuda {

namespace {

[[noreturn]] void no_cuda() { throw InvalidOption("backend cuda: this library was built without the CUDA backend"); }

class NoDeviceResource final : public MemoryResource {
 public:
  void* allocate(std::size_t, void*) override { no_cuda(); }
  void deallocate(void*, std::size_t, void*) noexcept override {}
};

}  // namespace

MemoryResource* default_memory_resource() {
  static NoDeviceResource r;
  return &r;
}

void release_cached_memory() {}

DeviceBvh::DeviceBvh(DeviceBvh&& other) noexcept { swap(other); }
DeviceBvh& DeviceBvh::operator=(DeviceBvh&& other) noexcept {
  DeviceBvh tmp(std::move(other));
  swap(tmp);
  return *this;
}
DeviceBvh::~DeviceBvh() { reset(); }
void DeviceBvh::swap(DeviceBvh& o) noexcept {
  std::swap(nodes_, o.nodes_);
  std::swap(prims_, o.prims_);
  std::swap(node_count_, o.node_count_);
  std::swap(prim_count_, o.prim_count_);
  std::swap(max_leaf_size_, o.max_leaf_size_);
  std::swap(input_primitives_, o.input_primitives_);
  std::swap(stats_, o.stats_);
  std::swap(memory_, o.memory_);
  std::swap(stream_, o.stream_);
}
void DeviceBvh::reset() noexcept {}  // never holds memory here
Bvh DeviceBvh::download() const {
  Bvh bvh;
  bvh.max_leaf_size = max_leaf_size_;
  bvh.input_primitives = input_primitives_;
  bvh.stats = stats_;
  return bvh;
}

DeviceBvh build_device(const TriangleMeshView&, const Options&, const DeviceContext&) { no_cuda(); }
DeviceBvh build_device(const BoxesView&, const Options&, const DeviceContext&) { no_cuda(); }

}  // namespace hlbvh::cuda
