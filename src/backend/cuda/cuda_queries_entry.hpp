// The host-memory entry points of the CUDA queries and refit, called by src/query/*.cpp when a
// QueryOptions asks for the GPU. Host-only declarations: no CUDA header, so g++ can include it.
// Defined in cuda_queries.cuh (compiled as part of cuda_build.cu).
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "hlbvh/bvh.hpp"
#include "hlbvh/query.hpp"
#include "pipeline/primitive_source.hpp"

namespace hlbvh::cuda {

/// Host arrays of `count` per-query counters to fill, or null.
struct QueryCounters {
  std::uint32_t* nodes = nullptr;
  std::uint32_t* prims = nullptr;
};

/// What a device batch leaves to the host: the smallest bad triangle met (0xffffffff: none) and
/// the queries whose path was deeper than the device stack (to be rerun on the CPU; their
/// answers and counters are not set).
struct DeviceReport {
  std::uint32_t bad = 0xffffffffu;
  std::vector<std::size_t> overflowed;
};

/// The tree, mesh and queries are copied to the current device, the answers back. The tree must
/// not be empty. Throws InvalidOption without a usable device, OutOfMemory, Error.
DeviceReport intersect_on_device(const Bvh& bvh, const pipeline::TriangleSource& mesh, const Ray* rays,
                                 std::size_t count, RayHit* out, QueryCounters counters);
DeviceReport occluded_on_device(const Bvh& bvh, const pipeline::TriangleSource& mesh, const Ray* rays,
                                std::size_t count, std::uint8_t* out, QueryCounters counters);
DeviceReport closest_points_on_device(const Bvh& bvh, const pipeline::TriangleSource& mesh, const float* points,
                                      std::size_t count, float max_distance, ClosestPoint* out, QueryCounters counters);

/// Refits the tree's boxes on the device; returns the smallest primitive that could not be boxed
/// (then the host tree is left unchanged) or 0xffffffff.
std::uint32_t refit_on_device(Bvh& bvh, const pipeline::TriangleSource& mesh);
std::uint32_t refit_on_device(Bvh& bvh, const pipeline::BoxSource& boxes);

}  // namespace hlbvh::cuda
