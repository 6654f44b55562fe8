// Embree 3 builders as Runners, timed like ours, with the same thread count (the device's
// "threads=N", and the process-wide tbb::global_control that main() sets, which Embree's TBB
// tasking obeys too).
//
// Traps handled here (see README.md):
//  - shared vertex buffers must be readable with 16-byte loads past the last vertex: the
//    vertices are copied once, outside the clock, into a 16-byte aligned buffer with padding;
//  - with scene quality LOW, each mesh is built with its own geometry quality: both are set;
//  - rtcBuildBVH reorders the primitive array in place: a fresh copy before every build;
//  - callbacks run on many threads, and `bounds` / the Morton builder's leaf primitives are
//    temporaries (embree_tree.cpp).
#include "embree_builders.hpp"

#include <embree3/rtcore.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <memory>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "embree_rays.hpp"
#include "embree_scene.hpp"
#include "embree_tree.hpp"
#include "hlbvh/bvh.hpp"
#include "hlbvh/validate.hpp"
#include "timing.hpp"

namespace hlbvh::bench {

namespace {

void on_error(void*, RTCError code, const char* message) {
  std::fprintf(stderr, "hlbvh_bench: Embree error %d: %s\n", static_cast<int>(code), message ? message : "");
}

// Triangle boxes, geomID 0, primID = triangle index. A triangle with a non-finite vertex is left
// out, as hlbvh::build excludes it (validate expects exactly the valid ones).
std::vector<RTCBuildPrimitive> build_primitives(const Mesh& mesh) {
  std::vector<RTCBuildPrimitive> prims;
  prims.reserve(mesh.num_triangles());
  for (std::size_t t = 0; t < mesh.num_triangles(); ++t) {
    float lo[3], hi[3];
    bool finite = true;
    for (int a = 0; a < 3; ++a) {
      lo[a] = hi[a] = mesh.vertices[3 * mesh.indices[3 * t] + a];
      for (int k = 1; k < 3; ++k) {
        const float x = mesh.vertices[3 * mesh.indices[3 * t + k] + a];
        lo[a] = std::min(lo[a], x);
        hi[a] = std::max(hi[a], x);
      }
      finite = finite && std::isfinite(lo[a]) && std::isfinite(hi[a]);
    }
    if (!finite) continue;
    RTCBuildPrimitive p{};
    p.lower_x = lo[0], p.lower_y = lo[1], p.lower_z = lo[2];
    p.upper_x = hi[0], p.upper_y = hi[1], p.upper_z = hi[2];
    p.geomID = 0;
    p.primID = static_cast<unsigned>(t);
    prims.push_back(p);
  }
  return prims;
}

// rtcCommitScene of a new scene per run; only the commit is timed.
class CommitRunner final : public Runner {
 public:
  CommitRunner(RTCDevice device, RTCBuildQuality q, const Mesh& mesh)
      : device_(device), quality_(q), buffers_(mesh) {}

  [[nodiscard]] std::string name() const override { return std::string("embree-commit-") + quality_name(quality_); }

  double run_once() override {
    RTCScene scene = buffers_.new_scene(device_, quality_);
    const auto t0 = Clock::now();
    rtcCommitScene(scene);
    const double ms = ms_since(t0);
    check(device_, "rtcCommitScene");
    rtcReleaseScene(scene);
    return ms;
  }

  [[nodiscard]] BuilderResult finish() override {
    BuilderResult r;
    r.builder = name();
    r.timed = "rtcCommitScene of a new scene (scene setup, attach and release not timed)";
    r.validation = "n/a";  // Embree's internal BVH is not readable through the API
    return r;
  }

 private:
  RTCDevice device_;
  RTCBuildQuality quality_;
  SceneBuffers buffers_;
};

// rtcBuildBVH into a new RTCBVH per run from a fresh copy of the primitives; only the build is
// timed. The last run's tree is converted to our format in finish() and kept for take_tree().
class BvhRunner final : public Runner {
 public:
  BvhRunner(RTCDevice device, RTCBuildQuality q, const EmbreeSettings& s, const Mesh& mesh,
            std::shared_ptr<const std::vector<RTCBuildPrimitive>> prims)
      : device_(device), quality_(q), settings_(s), mesh_(mesh), prims_(std::move(prims)) {}
  ~BvhRunner() override { release(); }
  BvhRunner(const BvhRunner&) = delete;
  BvhRunner& operator=(const BvhRunner&) = delete;

  [[nodiscard]] std::string name() const override { return std::string("embree-bvh-") + quality_name(quality_); }

  double run_once() override {
    release();
    work_ = *prims_;  // Embree reorders the array it is given
    bvh_ = rtcNewBVH(device_);
    RTCBuildArguments a = rtcDefaultBuildArguments();
    a.byteSize = sizeof(a);
    a.buildQuality = quality_;  // LOW: Morton builder; MEDIUM: binned SAH builder
    a.buildFlags = RTC_BUILD_FLAG_NONE;
    a.maxBranchingFactor = 2;
    a.maxDepth = 1024;
    a.sahBlockSize = 1;
    a.minLeafSize = settings_.min_leaf_size;
    a.maxLeafSize = settings_.max_leaf_size;
    a.traversalCost = 1.0f;
    a.intersectionCost = 1.0f;
    set_tree_callbacks(a);
    a.bvh = bvh_;
    a.primitives = work_.data();
    a.primitiveCount = work_.size();
    a.primitiveArrayCapacity = work_.size();
    const auto t0 = Clock::now();
    root_ = rtcBuildBVH(&a);
    const double ms = ms_since(t0);
    check(device_, "rtcBuildBVH");
    return ms;
  }

  [[nodiscard]] BuilderResult finish() override {
    BuilderResult r;
    r.builder = name();
    r.timed = "rtcBuildBVH call (primitive copy, rtcNewBVH, conversion and release not timed)";
    std::string error;
    tree_ = to_bvh(root_, mesh_.num_triangles(), settings_.max_leaf_size, error);
    release();
    if (!error.empty()) {
      tree_ = Bvh{};  // partial: not for tracing
      r.validation = error;
      return r;
    }
    r.nodes = tree_.nodes.size();
    r.sah = sah_cost(tree_);
    const ValidationResult v = validate(tree_, mesh_.view());
    r.validation = v ? "ok" : v.message;
    if (!v) tree_ = Bvh{};
    return r;
  }

  [[nodiscard]] Bvh take_tree() override { return std::move(tree_); }

 private:
  void release() {
    if (bvh_) rtcReleaseBVH(bvh_);  // frees every node the callbacks allocated
    bvh_ = nullptr;
    root_ = nullptr;
  }

  RTCDevice device_;
  RTCBuildQuality quality_;
  EmbreeSettings settings_;
  const Mesh& mesh_;
  std::shared_ptr<const std::vector<RTCBuildPrimitive>> prims_;
  std::vector<RTCBuildPrimitive> work_;
  RTCBVH bvh_ = nullptr;
  void* root_ = nullptr;
  Bvh tree_;  // the converted tree of the last run, after finish()
};

}  // namespace

struct EmbreeBench::Impl {
  EmbreeSettings settings;
  std::string config;
  RTCDevice device = nullptr;
};

EmbreeBench::EmbreeBench(const EmbreeSettings& settings) : impl_(std::make_unique<Impl>()) {
  impl_->settings = settings;
  if (settings.max_leaf_size < 1 || settings.max_leaf_size > RTC_BUILD_MAX_PRIMITIVES_PER_LEAF)
    throw std::runtime_error("rtcBuildBVH takes maxLeafSize 1 to 32 (RTC_BUILD_MAX_PRIMITIVES_PER_LEAF); "
                             "--max-leaf-size gave " + std::to_string(settings.max_leaf_size));
  std::string config = "threads=" + std::to_string(settings.threads);
  if (!settings.extra_config.empty()) config += "," + settings.extra_config;
  impl_->config = config;
  impl_->device = rtcNewDevice(config.c_str());
  if (!impl_->device) throw std::runtime_error("Embree: rtcNewDevice(\"" + config + "\") failed");
  rtcSetDeviceErrorFunction(impl_->device, on_error, nullptr);
}

EmbreeBench::~EmbreeBench() {
  if (impl_ && impl_->device) rtcReleaseDevice(impl_->device);
}

bool EmbreeBench::available() { return true; }

std::string EmbreeBench::version() { return RTC_VERSION_STRING; }

std::string EmbreeBench::bvh_arguments() const {
  const EmbreeSettings& s = impl_->settings;
  return "device \"" + impl_->config + "\"; rtcBuildBVH maxBranchingFactor=2 maxDepth=1024 sahBlockSize=1 minLeafSize=" + std::to_string(s.min_leaf_size) +
         " maxLeafSize=" + std::to_string(s.max_leaf_size) + " traversalCost=1 intersectionCost=1";
}

std::vector<std::unique_ptr<Runner>> EmbreeBench::runners(const Mesh& mesh) {
  auto prims = std::make_shared<const std::vector<RTCBuildPrimitive>>(build_primitives(mesh));
  std::vector<std::unique_ptr<Runner>> r;
  r.push_back(std::make_unique<CommitRunner>(impl_->device, RTC_BUILD_QUALITY_LOW, mesh));
  r.push_back(std::make_unique<CommitRunner>(impl_->device, RTC_BUILD_QUALITY_MEDIUM, mesh));
  r.push_back(std::make_unique<BvhRunner>(impl_->device, RTC_BUILD_QUALITY_LOW, impl_->settings, mesh, prims));
  r.push_back(std::make_unique<BvhRunner>(impl_->device, RTC_BUILD_QUALITY_MEDIUM, impl_->settings, mesh, prims));
  return r;
}

std::vector<std::unique_ptr<Tracer>> EmbreeBench::tracers(const Mesh& mesh) {
  std::vector<std::unique_ptr<Tracer>> r;
  r.push_back(make_embree_tracer(impl_->device, RTC_BUILD_QUALITY_MEDIUM, mesh, impl_->settings.threads));
  r.push_back(make_embree_tracer(impl_->device, RTC_BUILD_QUALITY_LOW, mesh, impl_->settings.threads));
  return r;
}

}  // namespace hlbvh::bench
