// Embree scenes over padded copies of the mesh buffers.
#include "embree_scene.hpp"

#include <cstdint>
#include <cstring>
#include <new>
#include <stdexcept>
#include <string>

namespace hlbvh::bench {

void check(RTCDevice device, const char* what) {
  const RTCError e = rtcGetDeviceError(device);
  if (e != RTC_ERROR_NONE)
    throw std::runtime_error(std::string("Embree: ") + what + " failed, error " + std::to_string(e));
}

const char* quality_name(RTCBuildQuality q) { return q == RTC_BUILD_QUALITY_LOW ? "low" : "medium"; }

SceneBuffers::AlignedBytes SceneBuffers::aligned_copy(const void* src, std::size_t bytes) {
  const std::size_t size = (bytes + 16 + 15) / 16 * 16;
  AlignedBytes buf(static_cast<unsigned char*>(std::aligned_alloc(16, size)));
  if (!buf) throw std::bad_alloc();
  std::memset(buf.get(), 0, size);
  if (bytes) std::memcpy(buf.get(), src, bytes);
  return buf;
}

SceneBuffers::SceneBuffers(const Mesh& mesh)
    : nv_(mesh.num_vertices()),
      nt_(mesh.num_triangles()),
      vertices_(aligned_copy(mesh.vertices.data(), mesh.vertices.size() * sizeof(float))),
      indices_(aligned_copy(mesh.indices.data(), mesh.indices.size() * sizeof(std::uint32_t))) {}

RTCScene SceneBuffers::new_scene(RTCDevice device, RTCBuildQuality q) const {
  RTCScene scene = rtcNewScene(device);
  rtcSetSceneFlags(scene, RTC_SCENE_FLAG_NONE);
  rtcSetSceneBuildQuality(scene, q);
  RTCGeometry g = rtcNewGeometry(device, RTC_GEOMETRY_TYPE_TRIANGLE);
  // With scene quality LOW Embree builds two levels and each mesh with its own quality: set
  // both, so LOW means the Morton mesh builder and MEDIUM the binned SAH one.
  rtcSetGeometryBuildQuality(g, q);
  rtcSetSharedGeometryBuffer(g, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, vertices_.get(), 0,
                             3 * sizeof(float), nv_);
  rtcSetSharedGeometryBuffer(g, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, indices_.get(), 0,
                             3 * sizeof(std::uint32_t), nt_);
  rtcCommitGeometry(g);
  rtcAttachGeometry(scene, g);
  rtcReleaseGeometry(g);
  check(device, "scene setup");
  return scene;
}

}  // namespace hlbvh::bench
