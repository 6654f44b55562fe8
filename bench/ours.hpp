// Timing our builders: the HLBVH (median after a warm-up) and the sweep SAH reference (once).
#pragma once

#include "hlbvh/mesh_io.hpp"
#include "hlbvh/options.hpp"
#include "results.hpp"

namespace hlbvh::bench {

/// Times hlbvh::build `repeat` times after one warm-up. Fills the "hlbvh" row and, in `mesh`,
/// the per-stage medians, the stage sum and the cluster count.
BuilderResult run_hlbvh(const Mesh& mesh, const Options& options, int repeat, MeshResult& out);

/// Times hlbvh::build_sweep once (serial and slow): the SAH yardstick.
BuilderResult run_sweep(const Mesh& mesh, const Options& options);

}  // namespace hlbvh::bench
