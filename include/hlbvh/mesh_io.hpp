// Loading triangle meshes from files (OBJ, PLY, STL, glTF and the other formats assimp reads).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "hlbvh/input.hpp"

namespace hlbvh {

/// An owned indexed triangle mesh, every mesh of the file merged with its node transforms applied.
struct Mesh {
  std::vector<float> vertices;         ///< x, y, z per vertex
  std::vector<std::uint32_t> indices;  ///< three per triangle

  [[nodiscard]] std::size_t num_vertices() const { return vertices.size() / 3; }
  [[nodiscard]] std::size_t num_triangles() const { return indices.size() / 3; }
  [[nodiscard]] TriangleMeshView view() const {
    return {vertices.data(), num_vertices(), indices.data(), num_triangles()};
  }
};

/// Loads every triangle of the file. Throws InvalidInput with one clear line when the file is
/// missing, unreadable, not a mesh, or holds no triangle.
[[nodiscard]] Mesh load_mesh(const std::string& path);

}  // namespace hlbvh
