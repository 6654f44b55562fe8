// The ray benchmark: our traversal (hlbvh::intersect) on each tree in our format, and Embree's
// rtcIntersect1 on its own committed scenes, all on the same rays with the same thread count,
// timed interleaved like the builders, with the agreement of their answers.
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "hlbvh/bvh.hpp"
#include "hlbvh/mesh_io.hpp"
#include "results.hpp"
#include "tracer.hpp"

namespace hlbvh::bench {

/// hlbvh::intersect with QueryOptions{cpu, threads} over one tree it owns. The clock covers the
/// whole call (its task_arena, the batch, the QueryStats totals).
class OurTracer final : public Tracer {
 public:
  OurTracer(std::string tree, Bvh bvh, const Mesh& mesh, int threads)
      : tree_(std::move(tree)), bvh_(std::move(bvh)), mesh_(mesh), threads_(threads) {}
  [[nodiscard]] std::string traverser() const override { return "hlbvh::intersect"; }
  [[nodiscard]] std::string tree() const override { return tree_; }
  [[nodiscard]] std::string timed() const override;
  double trace(const std::vector<Ray>& rays, std::vector<RayHit>& hits) override;
  [[nodiscard]] std::optional<double> nodes_per_ray() const override { return nodes_per_ray_; }
  [[nodiscard]] std::optional<double> prims_per_ray() const override { return prims_per_ray_; }

 private:
  std::string tree_;
  Bvh bvh_;
  const Mesh& mesh_;
  int threads_;
  std::optional<double> nodes_per_ray_, prims_per_ray_;
};

struct RayBenchSettings {
  int threads = 1;
  int repeat = 7;                  ///< timed runs after one warm-up
  int width = 1024, height = 576;  ///< primary rays
  std::size_t diffuse = std::size_t{1} << 19;
  std::uint64_t seed = 0x5eed;
};

/// Makes both ray sets of `mesh` and traces each with ours on every non-empty tree of `trees`
/// (name, tree; in row order) and with every tracer of `embree`; fills out.ray_sets and out.rays.
void bench_rays(const Mesh& mesh, std::vector<std::pair<std::string, Bvh>> trees,
                std::vector<std::unique_ptr<Tracer>> embree, const RayBenchSettings& settings, MeshResult& out);

}  // namespace hlbvh::bench
