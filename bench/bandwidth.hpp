// The memory-bandwidth floor: what a parallel memcpy achieves, and the bytes our build must move.
#pragma once

#include <cstddef>

#include "results.hpp"

namespace hlbvh::bench {

/// Bytes per second of a parallel memcpy of `bytes` into another buffer, counting the bytes read
/// plus the bytes written. Both buffers are touched first; the best of 10 runs after a warm-up
/// (the highest bandwidth, so the floor derived from it is the lowest). Runs on however many
/// threads the caller's tbb::global_control allows.
[[nodiscard]] double measure_copy_bandwidth(std::size_t bytes);

/// The bytes the hlbvh pipeline must read and write for this input, per stage (see the terms).
[[nodiscard]] ByteModel pipeline_bytes(std::size_t triangles, std::size_t vertices,
                                       std::size_t clusters, std::size_t output_nodes, int morton_bits);

}  // namespace hlbvh::bench
