// One traverser over one acceleration structure, traced a whole ray set at a time, so that the
// ray benchmark can interleave traversers as the build benchmark interleaves builders.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "hlbvh/query.hpp"

namespace hlbvh::bench {

class Tracer {
 public:
  virtual ~Tracer() = default;
  /// The traversal: "hlbvh::intersect" or "rtcIntersect1".
  [[nodiscard]] virtual std::string traverser() const = 0;
  /// The tree it walks: hlbvh, sweep, embree-bvh-low, ..., embree-commit-medium, ...
  [[nodiscard]] virtual std::string tree() const = 0;
  /// Closest hit of every ray into `hits` (resized to match, in our RayHit convention: a miss is
  /// t = +inf, prim = kNoPrim); returns the milliseconds of the traversal only.
  virtual double trace(const std::vector<Ray>& rays, std::vector<RayHit>& hits) = 0;
  /// Nodes visited per ray in the last trace, where the traverser counts them.
  [[nodiscard]] virtual std::optional<double> nodes_per_ray() const { return std::nullopt; }
  /// Primitive tests per ray in the last trace, likewise.
  [[nodiscard]] virtual std::optional<double> prims_per_ray() const { return std::nullopt; }
  /// What the clock covers, one phrase.
  [[nodiscard]] virtual std::string timed() const = 0;
};

}  // namespace hlbvh::bench
