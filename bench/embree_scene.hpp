// The mesh as an Embree triangle geometry: padded, aligned copies of its buffers, and new scenes
// over them (used by the commit timing and by the ray reference).
#pragma once

#include <embree3/rtcore.h>

#include <cstddef>
#include <cstdlib>
#include <memory>

#include "hlbvh/mesh_io.hpp"

namespace hlbvh::bench {

/// Throws std::runtime_error when the device has an error pending.
void check(RTCDevice device, const char* what);

/// "low" or "medium".
[[nodiscard]] const char* quality_name(RTCBuildQuality q);

class SceneBuffers {
 public:
  /// Copies the vertices and indices once into 16-byte aligned buffers with at least 16 zero
  /// bytes of padding: Embree reads shared vertex buffers with 16-byte loads past the end.
  explicit SceneBuffers(const Mesh& mesh);

  /// A new scene (flags none, scene and geometry build quality `q`) holding one triangle
  /// geometry over the shared buffers, attached and not yet committed. The caller releases it;
  /// the buffers must outlive it.
  [[nodiscard]] RTCScene new_scene(RTCDevice device, RTCBuildQuality q) const;

 private:
  struct FreeDeleter {
    void operator()(void* p) const { std::free(p); }
  };
  using AlignedBytes = std::unique_ptr<unsigned char, FreeDeleter>;
  static AlignedBytes aligned_copy(const void* src, std::size_t bytes);

  std::size_t nv_, nt_;
  AlignedBytes vertices_, indices_;
};

}  // namespace hlbvh::bench
