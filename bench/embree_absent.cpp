// EmbreeBench when the build found no Embree 3: nothing to compare with, and the report says so.
#include "embree_builders.hpp"

namespace hlbvh::bench {

struct EmbreeBench::Impl {};

EmbreeBench::EmbreeBench(const EmbreeSettings&) {}
EmbreeBench::~EmbreeBench() = default;
bool EmbreeBench::available() { return false; }
std::string EmbreeBench::version() { return {}; }
std::string EmbreeBench::bvh_arguments() const { return {}; }
std::vector<std::unique_ptr<Runner>> EmbreeBench::runners(const Mesh&) { return {}; }
std::vector<std::unique_ptr<Tracer>> EmbreeBench::tracers(const Mesh&) { return {}; }

}  // namespace hlbvh::bench
