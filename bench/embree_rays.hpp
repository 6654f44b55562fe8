// Embree's own closest-hit traversal, the reference of the ray benchmark.
#pragma once

#include <embree3/rtcore.h>

#include <memory>

#include "hlbvh/mesh_io.hpp"
#include "tracer.hpp"

namespace hlbvh::bench {

/// rtcIntersect1 per ray, in a tbb::parallel_for over chunks of 64 rays inside a task_arena of
/// `threads` workers (as hlbvh::intersect runs), on a scene of `mesh` committed here at build
/// quality `q` (not timed). Keeps `device`, which must outlive it.
[[nodiscard]] std::unique_ptr<Tracer> make_embree_tracer(RTCDevice device, RTCBuildQuality q, const Mesh& mesh,
                                                         int threads);

}  // namespace hlbvh::bench
