// Loading the subcommands' mesh files.
#pragma once

#include <fmt/core.h>

#include <cstdio>
#include <string>

#include "hlbvh/mesh_io.hpp"

namespace hlbvh::cli {

/// load_mesh, with what the file's reader warned of (faces it dropped, ...) on stderr: the
/// mesh may lack part of the file, and saying so is the difference from silent data loss.
inline Mesh load_mesh_reporting(const std::string& path) {
  Mesh mesh = load_mesh(path);
  for (const std::string& w : mesh.warnings) fmt::print(stderr, "hlbvh: warning: '{}': {}\n", path, w);
  return mesh;
}

}  // namespace hlbvh::cli
