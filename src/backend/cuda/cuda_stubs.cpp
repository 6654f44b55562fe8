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
