// The public HLBVH entry points on the CPU backend (and the dispatch to CUDA when asked for).
#include <cstdint>
#include <limits>
#include <string>

#include <tbb/task_arena.h>

#include "backend/cpu/cpu_backend.hpp"
#include "hlbvh/build.hpp"
#include "hlbvh/errors.hpp"
#include "pipeline/run_pipeline.hpp"
#include "pipeline/build_params.hpp"
#if HLBVH_WITH_CUDA
#include "backend/cuda/cuda_entry.hpp"
#endif

namespace hlbvh {

namespace {

template <class Key, class Src>
Bvh build_on_cpu(const Src& src, const Options& options) {
  cpu::Backend be;
  pipeline::BuildState<cpu::Backend, Key> state;
  Bvh bvh;
  // Finalize writes straight into the result: no second copy of the output.
  state.output_memory = [&bvh](std::uint32_t nodes, std::uint32_t prims) {
    bvh.nodes.resize(nodes);
    bvh.prim_order.resize(prims);
    return std::pair<Node*, std::uint32_t*>{bvh.nodes.data(), bvh.prim_order.data()};
  };
  const pipeline::PipelineOutcome r = pipeline::run_pipeline(be, src, pipeline::build_params(options), state);
  if (r.bad_index_primitive != core::kInvalid) pipeline::throw_index_error(src, r.bad_index_primitive);

  bvh.max_leaf_size = static_cast<std::uint32_t>(options.max_leaf_size);
  bvh.input_primitives = src.count;
  pipeline::fill_stats(bvh.stats, r, src.count, "cpu", be.peak_bytes() + pipeline::output_bytes(bvh));
  return bvh;
}

template <class Src>
Bvh build_any(const Src& src, const Options& options) {
  check_options(options);
  if (options.backend == Backend::cuda || (options.backend == Backend::automatic && cuda_available())) {
#if HLBVH_WITH_CUDA
    return cuda::build_from_host(src, options);
#else
    throw InvalidOption("backend cuda: this library was built without the CUDA backend");
#endif
  }
  auto run = [&] {
    return options.morton_bits == 63 ? build_on_cpu<std::uint64_t>(src, options)
                                     : build_on_cpu<std::uint32_t>(src, options);
  };
  // An arena only when it changes the thread count: making one costs each build a hand-over of
  // the workers.
  if (options.threads == 0 || options.threads == tbb::this_task_arena::max_concurrency()) return run();
  tbb::task_arena arena(options.threads);
  return arena.execute(run);
}

}  // namespace

Bvh build(const TriangleMeshView& mesh, const Options& options) {
  return build_any(pipeline::triangle_source(mesh), options);
}

Bvh build_boxes(const BoxesView& boxes, const Options& options) {
  return build_any(pipeline::box_source(boxes), options);
}

#if !HLBVH_WITH_CUDA
bool cuda_available() { return false; }
#endif

}  // namespace hlbvh
