// The path of a file in the repository's scenes/ folder, for tests that read one.
#pragma once

#include <cstdlib>
#include <string>

namespace hlbvh::test {

/// `name` in $HLBVH_SCENE_DIR when that is set (a test binary built in one checkout and run in
/// another: scripts/gpu-bundle.sh's, on a GPU machine), else in the folder the tests were
/// configured with.
inline std::string shipped_scene(const std::string& name) {
  const char* dir = std::getenv("HLBVH_SCENE_DIR");
  return std::string(dir && *dir ? dir : HLBVH_SCENE_DIR) + "/" + name;
}

}  // namespace hlbvh::test
