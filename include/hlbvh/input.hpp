// Non-owning views of the primitives a BVH is built over.
#pragma once

#include <cstddef>
#include <cstdint>

namespace hlbvh {

/// Triangles as a vertex array (x, y, z floats, tightly packed) and an optional index array
/// (three vertex indices per triangle). Without indices the vertices are a triangle soup:
/// triangle i is vertices 3i, 3i+1, 3i+2 and `num_vertices` must be a multiple of 3.
struct TriangleMeshView {
  const float* vertices = nullptr;
  std::size_t num_vertices = 0;
  const std::uint32_t* indices = nullptr;  // nullptr: triangle soup
  std::size_t num_triangles = 0;           // a soup has num_vertices / 3: leave 0 or give that

  [[nodiscard]] std::size_t triangle_count() const {
    return indices ? num_triangles : num_vertices / 3;
  }
};

/// Axis-aligned boxes as two arrays of (x, y, z) floats.
struct BoxesView {
  const float* lo = nullptr;
  const float* hi = nullptr;
  std::size_t count = 0;
};

}  // namespace hlbvh
