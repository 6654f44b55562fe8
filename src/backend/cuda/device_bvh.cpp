// The ownership side of DeviceBvh, the same with and without the CUDA backend (without it a
// DeviceBvh never holds memory).
#include <utility>

#include "hlbvh/cuda.hpp"

namespace hlbvh::cuda {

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

void DeviceBvh::reset() noexcept {
  if (nodes_) memory_->deallocate(nodes_, node_count_ * sizeof(Node), stream_);
  if (prims_) memory_->deallocate(prims_, prim_count_ * sizeof(std::uint32_t), stream_);
  nodes_ = nullptr;
  prims_ = nullptr;
  node_count_ = 0;
  prim_count_ = 0;
}

}  // namespace hlbvh::cuda
