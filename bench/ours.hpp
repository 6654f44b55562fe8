// Our builders: the HLBVH as a Runner (timed many times) and the sweep SAH reference (once).
#pragma once

#include <vector>

#include "hlbvh/bvh.hpp"
#include "hlbvh/mesh_io.hpp"
#include "hlbvh/options.hpp"
#include "results.hpp"
#include "runner.hpp"

namespace hlbvh::bench {

/// hlbvh::build. The clock covers the whole call (thread arena, every stage, the copy into the
/// returned Bvh); freeing the previous tree happens before the clock starts.
class HlbvhRunner final : public Runner {
 public:
  HlbvhRunner(const Mesh& mesh, const Options& options) : mesh_(mesh), options_(options) {}
  [[nodiscard]] std::string name() const override { return "hlbvh"; }
  double run_once() override;
  [[nodiscard]] BuilderResult finish() override;
  [[nodiscard]] Bvh take_tree() override;
  /// Per-stage medians over the runs after the first (the warm-up), the median stage sum, and
  /// the cluster count, into `out`.
  void stage_stats(MeshResult& out) const;

 private:
  const Mesh& mesh_;
  Options options_;
  Bvh last_;
  bool valid_ = false;  // last_ passed validation in finish()
  std::vector<BuildStats> runs_;
};

/// Times hlbvh::build_sweep once (serial and slow): the SAH yardstick. The tree goes to `tree`
/// when given and valid (else `tree` is left empty).
[[nodiscard]] BuilderResult run_sweep(const Mesh& mesh, const Options& options, Bvh* tree = nullptr);

/// SAH, node count and validation of a tree in our format.
void describe_tree(const Bvh& bvh, const Mesh& mesh, BuilderResult& r);

}  // namespace hlbvh::bench
