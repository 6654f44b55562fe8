// Host-side input checks and backend choice shared by the query and refit entry points.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>

#include "hlbvh/build.hpp"
#include "hlbvh/bvh.hpp"
#include "hlbvh/errors.hpp"
#include "hlbvh/input.hpp"
#include "hlbvh/query.hpp"
#include "pipeline/build_params.hpp"
#include "pipeline/primitive_source.hpp"

namespace hlbvh::query {

/// The mesh as a source, after the build's own checks, and matched to the tree's input size.
inline pipeline::TriangleSource checked_mesh(const Bvh& bvh, const TriangleMeshView& mesh, const char* what) {
  const pipeline::TriangleSource src = pipeline::triangle_source(mesh);
  if (src.count != bvh.input_primitives)
    throw InvalidInput(std::string(what) + ": the mesh has " + std::to_string(src.count) +
                       " triangles but the tree was built over " + std::to_string(bvh.input_primitives));
  return src;
}

inline pipeline::BoxSource checked_boxes(const Bvh& bvh, const BoxesView& boxes, const char* what) {
  const pipeline::BoxSource src = pipeline::box_source(boxes);
  if (src.count != bvh.input_primitives)
    throw InvalidInput(std::string(what) + ": " + std::to_string(src.count) +
                       " boxes given but the tree was built over " + std::to_string(bvh.input_primitives));
  return src;
}

/// Arrays of a batch: null with a non-zero count is an error.
inline void check_array(const void* p, std::size_t count, const char* what, const char* name) {
  if (count > 0 && p == nullptr) throw InvalidInput(std::string(what) + ": " + name + " is null");
}

/// Names what is wrong with triangle `prim` of the source (found by a query or a refit).
[[noreturn]] inline void throw_bad_triangle(const pipeline::TriangleSource& src, std::uint32_t prim, const char* what) {
  if (prim >= src.count)
    throw InvalidInput(std::string(what) + ": the tree refers to triangle " + std::to_string(prim) +
                       " but the mesh has " + std::to_string(src.count) + " (not the tree's mesh?)");
  if (!src.indices_ok(prim)) pipeline::throw_index_error(src, prim);
  throw InvalidInput(std::string(what) + ": triangle " + std::to_string(prim) +
                     " has a NaN or infinite vertex (a refit cannot exclude it; rebuild instead)");
}

[[noreturn]] inline void throw_bad_box(const pipeline::BoxSource& src, std::uint32_t prim, const char* what) {
  if (prim >= src.count)
    throw InvalidInput(std::string(what) + ": the tree refers to box " + std::to_string(prim) + " but only " +
                       std::to_string(src.count) + " are given");
  throw InvalidInput(std::string(what) + ": box " + std::to_string(prim) +
                     " has a NaN or infinite coordinate or lo > hi (a refit cannot exclude it; rebuild instead)");
}

/// Throws InvalidOption unless 0 <= threads <= kMaxThreads (oneTBB's arena crashes far above).
inline void check_threads(int threads) {
  if (threads < 0 || threads > kMaxThreads)
    throw InvalidOption("threads must be between 0 (all cores) and " + std::to_string(kMaxThreads) + ", got " +
                        std::to_string(threads));
}

/// True when the batch runs on the CUDA backend. Throws InvalidOption when asked for CUDA in a
/// library without it, or for a thread count out of range.
inline bool on_cuda(const QueryOptions& options) {
  check_threads(options.threads);
  if (options.backend == Backend::cuda) {
#if HLBVH_WITH_CUDA
    return true;
#else
    throw InvalidOption("backend cuda: this library was built without the CUDA backend");
#endif
  }
#if HLBVH_WITH_CUDA
  return options.backend == Backend::automatic && cuda_available();
#else
  return false;
#endif
}

}  // namespace hlbvh::query
