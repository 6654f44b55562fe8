// rtcIntersect1 over a committed scene, one ray at a time, on TBB workers.
#include "embree_rays.hpp"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <cmath>
#include <string>

#include "embree_scene.hpp"
#include "timing.hpp"

namespace hlbvh::bench {

namespace {

class EmbreeTracer final : public Tracer {
 public:
  EmbreeTracer(RTCDevice device, RTCBuildQuality q, const Mesh& mesh, int threads)
      : device_(device), quality_(q), buffers_(mesh), threads_(threads) {
    scene_ = buffers_.new_scene(device_, quality_);
    rtcCommitScene(scene_);
    check(device_, "rtcCommitScene");
  }
  ~EmbreeTracer() override { rtcReleaseScene(scene_); }
  EmbreeTracer(const EmbreeTracer&) = delete;
  EmbreeTracer& operator=(const EmbreeTracer&) = delete;

  [[nodiscard]] std::string traverser() const override { return "rtcIntersect1"; }
  [[nodiscard]] std::string tree() const override { return std::string("embree-commit-") + quality_name(quality_); }
  [[nodiscard]] std::string timed() const override {
    return "a task_arena of N threads and the parallel_for of rtcIntersect1 over 64-ray chunks, RTCRayHit filled from our Ray and read back into "
           "our RayHit inside the loop";
  }

  double trace(const std::vector<Ray>& rays, std::vector<RayHit>& hits) override {
    hits.resize(rays.size());
    const auto t0 = Clock::now();
    tbb::task_arena arena(threads_);  // as hlbvh::intersect does, inside its call
    arena.execute([&] {
      tbb::parallel_for(tbb::blocked_range<std::size_t>(0, rays.size(), 64),
                        [&](const tbb::blocked_range<std::size_t>& r) {
                          RTCIntersectContext context;
                          rtcInitIntersectContext(&context);
                          for (std::size_t i = r.begin(); i != r.end(); ++i) hits[i] = trace_one(context, rays[i]);
                        });
    });
    const double ms = ms_since(t0);
    check(device_, "rtcIntersect1");
    return ms;
  }

 private:
  RayHit trace_one(RTCIntersectContext& context, const Ray& ray) const {
    RTCRayHit rh;
    rh.ray.org_x = ray.origin[0];
    rh.ray.org_y = ray.origin[1];
    rh.ray.org_z = ray.origin[2];
    rh.ray.dir_x = ray.dir[0];
    rh.ray.dir_y = ray.dir[1];
    rh.ray.dir_z = ray.dir[2];
    rh.ray.tnear = ray.t_min;
    rh.ray.tfar = ray.t_max;
    rh.ray.time = 0.0f;
    rh.ray.mask = ~0u;
    rh.ray.id = 0;
    rh.ray.flags = 0;
    rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
    rh.hit.primID = RTC_INVALID_GEOMETRY_ID;
    rh.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
    rtcIntersect1(scene_, &context, &rh);
    if (rh.hit.geomID == RTC_INVALID_GEOMETRY_ID) return RayHit{INFINITY, kNoPrim, 0.0f, 0.0f};
    return RayHit{rh.ray.tfar, rh.hit.primID, rh.hit.u, rh.hit.v};
  }

  RTCDevice device_;
  RTCBuildQuality quality_;
  SceneBuffers buffers_;
  int threads_;
  RTCScene scene_ = nullptr;
};

}  // namespace

std::unique_ptr<Tracer> make_embree_tracer(RTCDevice device, RTCBuildQuality q, const Mesh& mesh, int threads) {
  return std::make_unique<EmbreeTracer>(device, q, mesh, threads);
}

}  // namespace hlbvh::bench
