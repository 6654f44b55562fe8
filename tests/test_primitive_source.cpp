// Primitive boxes: the host computes a triangle's box in SSE registers; it must give the scalar
// result bit for bit (zeros as +0) and flag every non-finite vertex.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <random>
#include <vector>

#include "core/vec3.hpp"
#include "pipeline/primitive_source.hpp"

namespace hlbvh {
namespace {

core::Vec3 at(const std::vector<float>& v, std::uint32_t i) { return {v[3 * i], v[3 * i + 1], v[3 * i + 2]}; }

TEST(PrimitiveSource, TriangleBoxesMatchTheScalarMinMaxAndFlagNonFiniteVertices) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> coord(-2.0f, 2.0f);
  const float inf = std::numeric_limits<float>::infinity(), nan = std::numeric_limits<float>::quiet_NaN();
  const std::uint32_t nv = 1000;
  std::vector<float> v(3 * nv);
  for (float& c : v) c = coord(rng);
  for (std::uint32_t k = 0; k < 3 * nv; k += 37) v[k] = (k % 2 ? -0.0f : 0.0f);
  v[3 * 17 + 1] = nan;
  v[3 * 400 + 2] = inf;
  v[3 * 401] = -inf;
  // The last vertex is read without a 16-byte load past the end of the array.
  std::vector<std::uint32_t> idx;
  for (std::uint32_t t = 0; t < 5000; ++t)
    for (int k = 0; k < 3; ++k) idx.push_back(t % 97 == 0 ? nv - 1 - k : static_cast<std::uint32_t>(rng() % nv));
  const pipeline::TriangleSource src{v.data(), nv, idx.data(), static_cast<std::uint32_t>(idx.size() / 3)};
  int non_finite = 0;
  for (std::uint32_t t = 0; t < src.count; ++t) {
    core::Aabb b;
    const bool finite = src.box(t, b);
    // The form prepare reads (SSE registers on the host) holds the same box and flag.
    core::Aabb stored;
    core::DefaultSweep::Box in_form;
    ASSERT_EQ(src.box_as<core::DefaultSweep>(t, stored, in_form), finite) << "triangle " << t;
    const core::Aabb back = core::DefaultSweep::aabb(in_form);
    if (finite) {
      ASSERT_EQ(std::memcmp(&stored, &b, sizeof b), 0) << "triangle " << t;
      ASSERT_EQ(std::memcmp(&back, &b, sizeof b), 0) << "triangle " << t;
    }
    const core::Vec3 p = at(v, idx[3 * t]), q = at(v, idx[3 * t + 1]), r = at(v, idx[3 * t + 2]);
    const float all[9] = {p.x, p.y, p.z, q.x, q.y, q.z, r.x, r.y, r.z};
    bool expect_finite = true;
    for (float c : all) expect_finite = expect_finite && std::isfinite(c);
    ASSERT_EQ(finite, expect_finite) << "triangle " << t;
    if (!expect_finite) {
      ++non_finite;
      continue;
    }
    const core::Vec3 lo = core::min3(p, core::min3(q, r)), hi = core::max3(p, core::max3(q, r));
    const float got[6] = {b.lo.x, b.lo.y, b.lo.z, b.hi.x, b.hi.y, b.hi.z};
    float want[6] = {lo.x, lo.y, lo.z, hi.x, hi.y, hi.z};
    for (float& w : want) w = w == 0.0f ? 0.0f : w;
    for (int k = 0; k < 6; ++k) {
      ASSERT_EQ(got[k], want[k]) << "triangle " << t << " lane " << k;
      ASSERT_EQ(std::signbit(got[k]), std::signbit(want[k])) << "a zero must be +0: triangle " << t << " lane " << k;
    }
  }
  EXPECT_GT(non_finite, 0);
}

}  // namespace
}  // namespace hlbvh
