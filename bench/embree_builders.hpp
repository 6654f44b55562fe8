// Embree 3 as the comparison: rtcCommitScene of a triangle geometry and rtcBuildBVH into a
// binary tree that is converted to our Node format (so sah_cost and validate run on it).
// Also Embree's own closest-hit traversal as the ray reference. With Embree absent
// (embree_absent.cpp) `available()` is false and `runners` and `tracers` return nothing.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "hlbvh/mesh_io.hpp"
#include "runner.hpp"
#include "tracer.hpp"

namespace hlbvh::bench {

struct EmbreeSettings {
  int threads = 1;              ///< "threads=N" in the device configuration
  unsigned max_leaf_size = 8;   ///< rtcBuildBVH maxLeafSize (at most 32)
  unsigned min_leaf_size = 1;   ///< rtcBuildBVH minLeafSize
  std::string extra_config;     ///< appended to the device configuration, e.g. "hugepages=0"
};

class EmbreeBench {
 public:
  /// Creates the Embree device; throws std::runtime_error when Embree refuses.
  explicit EmbreeBench(const EmbreeSettings& settings);
  ~EmbreeBench();
  EmbreeBench(const EmbreeBench&) = delete;
  EmbreeBench& operator=(const EmbreeBench&) = delete;

  [[nodiscard]] static bool available();
  [[nodiscard]] static std::string version();  ///< empty when absent
  [[nodiscard]] std::string bvh_arguments() const;  ///< device configuration and rtcBuildBVH settings, one line

  /// Runners of embree-commit-low, embree-commit-medium, embree-bvh-low, embree-bvh-medium.
  /// They keep references to `mesh` and to this object, which must outlive them.
  [[nodiscard]] std::vector<std::unique_ptr<Runner>> runners(const Mesh& mesh);

  /// The ray reference: rtcIntersect1 on a committed scene of `mesh` at build quality MEDIUM,
  /// then LOW (committed here, not timed). They keep a reference to this object's device.
  [[nodiscard]] std::vector<std::unique_ptr<Tracer>> tracers(const Mesh& mesh);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace hlbvh::bench
