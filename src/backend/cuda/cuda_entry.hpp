// The host-memory entry points of the CUDA backend, called by the host dispatch in
// src/backend/cpu/cpu_build.cpp. Host-only declarations: no CUDA header, so g++ can include it.
#pragma once

#include "hlbvh/bvh.hpp"
#include "hlbvh/options.hpp"
#include "pipeline/primitive_source.hpp"

namespace hlbvh::cuda {

/// Copies the source's host arrays to the current CUDA device, builds there and copies the tree
/// back: the same bytes as the CPU backend. Throws InvalidOption when no CUDA device is usable,
/// InvalidInput for an index out of range (the CPU backend's message), OutOfMemory when device
/// memory runs out, Error for any other CUDA failure. `options` must have passed check_options.
Bvh build_from_host(const pipeline::TriangleSource& src, const Options& options);
Bvh build_from_host(const pipeline::BoxSource& src, const Options& options);

}  // namespace hlbvh::cuda
