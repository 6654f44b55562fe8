// Entry points of the builders.
#pragma once

#include "hlbvh/bvh.hpp"
#include "hlbvh/input.hpp"
#include "hlbvh/options.hpp"

namespace hlbvh {

/// Builds the HLBVH over triangles. Triangles with a NaN/Inf vertex are excluded and counted in
/// `stats.excluded`; degenerate (zero-area) triangles are kept. Throws InvalidInput for an index
/// out of range (naming the triangle), InvalidOption for bad options. No valid primitive gives
/// an empty BVH.
[[nodiscard]] Bvh build(const TriangleMeshView& mesh, const Options& options = {});

/// Builds the HLBVH over boxes. Boxes with NaN/Inf or lo > hi on an axis are excluded.
[[nodiscard]] Bvh build_boxes(const BoxesView& boxes, const Options& options = {});

/// The quality yardstick: a serial top-down full-sweep SAH build (every split position along
/// each axis of centroid-sorted primitives). Honours max_leaf_size and the cost constants.
[[nodiscard]] Bvh build_sweep(const TriangleMeshView& mesh, const Options& options = {});
[[nodiscard]] Bvh build_sweep_boxes(const BoxesView& boxes, const Options& options = {});

/// True when this library was built with the CUDA backend and a CUDA device is usable now: a
/// driver new enough for the runtime it was built with, and a current device whose compute
/// capability one of the compiled architectures covers (checked once per process).
[[nodiscard]] bool cuda_available();

}  // namespace hlbvh
