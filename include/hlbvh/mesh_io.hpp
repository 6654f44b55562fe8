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
  /// What the file's reader (assimp) warned of while reading it, one line each (at most 20).
  /// Some concern the geometry: faces it dropped (a glTF index out of range, an STL facet of
  /// four vertices), a file it read to an unexpected end; then the mesh lacks part of what the
  /// file meant to hold. Others concern only what the builder does not read (a missing
  /// material file). Empty for a clean file. The command-line tools print these to stderr.
  std::vector<std::string> warnings;

  [[nodiscard]] std::size_t num_vertices() const { return vertices.size() / 3; }
  [[nodiscard]] std::size_t num_triangles() const { return indices.size() / 3; }
  [[nodiscard]] TriangleMeshView view() const {
    return {vertices.data(), num_vertices(), indices.data(), num_triangles()};
  }
};

/// Loads every triangle of the file. Throws InvalidInput with one clear line when the file is
/// missing, unreadable, not a mesh, holds no triangle, or is a PLY file whose body does not
/// hold what its header announces. What the reader skipped with a warning is in
/// Mesh::warnings. Safe to call from several threads at once; they take turns where the
/// application installed an assimp logger of its own (assimp's formats every message in one
/// shared buffer). Where it installed none, the first call installs one of hlbvh's for the
/// rest of the process, which passes every message on to the streams attached to it later, as
/// assimp's own does (and may be replaced by DefaultLogger::create or kill at any time).
[[nodiscard]] Mesh load_mesh(const std::string& path);

}  // namespace hlbvh
