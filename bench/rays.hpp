// The ray sets of the ray benchmark: primary rays of a camera fitted to the mesh, and diffuse
// rays leaving random points of the surface. Both are deterministic.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "hlbvh/mesh_io.hpp"
#include "hlbvh/query.hpp"

namespace hlbvh::bench {

struct RaySet {
  std::string name;  ///< "primary" or "diffuse"
  std::string how;   ///< one line: how the rays were made
  std::vector<Ray> rays;
};

/// The primary rays of `hlbvh render`: render::fit_camera on the box of the valid triangles and
/// render::primary_rays, one ray per pixel centre.
[[nodiscard]] RaySet primary_rays(const Mesh& mesh, int width, int height);

/// `count` rays from random surface points: a triangle chosen with probability proportional to
/// its area, a uniform point on it, a side of it (each with probability 1/2), the origin moved
/// off the surface along that side's normal by 2^-16 times the largest coordinate magnitude of
/// the mesh box, and a cosine-distributed direction about that normal. t in [0, inf].
/// Deterministic for a given seed (our own generator, no std distributions).
[[nodiscard]] RaySet diffuse_rays(const Mesh& mesh, std::size_t count, std::uint64_t seed);

}  // namespace hlbvh::bench
