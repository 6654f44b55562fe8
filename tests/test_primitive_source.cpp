// Primitive boxes: the host computes a triangle's box in SSE registers; it must give the scalar
// result bit for bit (zeros as +0) and flag every non-finite vertex. The prepare pass's summary of
// a range (bounds, centroid bounds, valid count, first bad index) must not depend on the form
// that computed it (scalar, SSE, or the SSE loop compiled for AVX).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <random>
#include <utility>
#include <vector>

#include "core/sweep_box.hpp"
#include "core/vec3.hpp"
#include "pipeline/prepare.hpp"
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

/// The summary of [b, e) by the portable loop in plain floats (what a device computes).
pipeline::PrepareSummary<core::ScalarSweep::Box> scalar_summary(const pipeline::TriangleSource& src, std::uint32_t b,
                                                               std::uint32_t e, core::Aabb* boxes) {
  using S = core::ScalarSweep;
  pipeline::PrepareSummary<S::Box> r{S::empty(), S::empty(), 0u, core::kInvalid};
  pipeline::summarize_range<S>(src, b, e, boxes, r);
  return r;
}

void expect_same_box(const core::Aabb& a, const core::Aabb& b, const char* what, std::uint32_t chunk) {
  EXPECT_EQ(std::memcmp(&a, &b, sizeof a), 0) << what << ", chunk at " << chunk;
}

TEST(PrimitiveSource, PrepareSummariesAgreeAcrossFormsWithBadTrianglesAnywhereInAChunk) {
  std::mt19937 rng(11);
  std::uniform_real_distribution<float> coord(-3.0f, 3.0f);
  const std::uint32_t nv = 600, tris = 2000;
  std::vector<float> v(3 * nv);
  for (float& c : v) c = coord(rng);
  v[3 * 5 + 2] = std::numeric_limits<float>::quiet_NaN();
  v[3 * 333] = -std::numeric_limits<float>::infinity();
  std::vector<std::uint32_t> idx(3 * tris);
  for (std::uint32_t& i : idx) i = static_cast<std::uint32_t>(rng() % (nv - 1));
  idx[3 * 100 + 1] = nv - 1;  // the last vertex (no 16-byte load) in the middle of a chunk
  idx[3 * 1999 + 2] = nv - 1;
  for (const bool with_bad_index : {false, true}) {
    if (with_bad_index) {  // out of range: reported, nothing else about it asserted
      idx[3 * 1500] = nv;
      idx[3 * 1700 + 2] = 0xffffffffu;  // no wrap to a small index on the way
    }
    for (const auto [indexed, prefetch] : {std::pair{true, false}, std::pair{true, true}, std::pair{false, false}}) {
      // The soup's last triangle ends on the last vertex; the prefetching loop (for scattered
      // vertices) must find what the plain one does, up to the last triangles (nothing past
      // the indices is read).
      const pipeline::TriangleSource src{v.data(), nv, indexed ? idx.data() : nullptr, indexed ? tris : nv / 3};
      int non_finite_chunks = 0;
      for (std::uint32_t b = 0; b < src.count; b += 64) {
        const std::uint32_t e = std::min(src.count, b + 64);
        std::vector<core::Aabb> fast_boxes(src.count), plain_boxes(src.count);
        pipeline::PrepareSummary<core::DefaultSweep::Box> fast{core::DefaultSweep::empty(), core::DefaultSweep::empty(), 0u,
                                                               core::kInvalid};
        pipeline::summarize<core::DefaultSweep>(src, b, e, fast_boxes.data(), fast, prefetch);
        const auto plain = scalar_summary(src, b, e, plain_boxes.data());
        EXPECT_EQ(fast.valid, plain.valid) << "chunk at " << b;
        EXPECT_EQ(fast.first_bad, plain.first_bad) << "chunk at " << b;
        if (plain.valid > 0) {
          expect_same_box(core::DefaultSweep::aabb(fast.box), core::ScalarSweep::aabb(plain.box), "bounds", b);
          expect_same_box(core::DefaultSweep::aabb(fast.cbox), core::ScalarSweep::aabb(plain.cbox), "centroid bounds", b);
        }
#if HLBVH_AVX_PREPARE
        // summarize() took the AVX loop where the CPU has it: the SSE loop must agree as well.
        std::vector<core::Aabb> sse_boxes(src.count);
        pipeline::PrepareSummary<core::SimdSweep::Box> sse{core::SimdSweep::empty(), core::SimdSweep::empty(), 0u,
                                                           core::kInvalid};
        pipeline::summarize_triangles_any(src, b, e, sse_boxes.data(), sse, prefetch);
        EXPECT_EQ(sse.valid, plain.valid) << "chunk at " << b;
        EXPECT_EQ(sse.first_bad, plain.first_bad) << "chunk at " << b;
        if (plain.valid > 0) {
          expect_same_box(core::SimdSweep::aabb(sse.box), core::ScalarSweep::aabb(plain.box), "SSE bounds", b);
          expect_same_box(core::SimdSweep::aabb(sse.cbox), core::ScalarSweep::aabb(plain.cbox), "SSE centroid bounds", b);
        }
        for (std::uint32_t t = b; t < e; ++t) {
          core::Aabb box;
          if (t < plain.first_bad && src.box(t, box)) expect_same_box(sse_boxes[t], plain_boxes[t], "SSE box", t);
        }
#endif
        if (plain.valid < e - b && plain.first_bad == core::kInvalid) ++non_finite_chunks;
        for (std::uint32_t t = b; t < e; ++t) {
          core::Aabb box;
          if (t < plain.first_bad && src.box(t, box)) expect_same_box(fast_boxes[t], plain_boxes[t], "box", t);
        }
      }
      EXPECT_GT(non_finite_chunks, 0) << "the mesh must exercise the redone chunks";
    }
  }
}

TEST(PrimitiveSource, ScatteredVerticesTellsMeshOrderFromRandomOrder) {
  // A grid written row by row: neighbouring triangles share vertices.
  const std::uint32_t side = 200;
  std::vector<float> v(3 * side * side, 0.0f);
  std::vector<std::uint32_t> grid;
  for (std::uint32_t y = 0; y + 1 < side; ++y)
    for (std::uint32_t x = 0; x + 1 < side; ++x) {
      const std::uint32_t a = y * side + x;
      for (const std::uint32_t i : {a, a + 1, a + side, a + 1, a + side + 1, a + side}) grid.push_back(i);
    }
  const auto tris = static_cast<std::uint32_t>(grid.size() / 3);
  EXPECT_FALSE((pipeline::TriangleSource{v.data(), side * side, grid.data(), tris}.scattered_vertices()));
  // The same triangles in a random order.
  std::vector<std::uint32_t> order(tris);
  for (std::uint32_t t = 0; t < tris; ++t) order[t] = t;
  std::shuffle(order.begin(), order.end(), std::mt19937(5));
  std::vector<std::uint32_t> shuffled;
  for (const std::uint32_t t : order)
    for (int k = 0; k < 3; ++k) shuffled.push_back(grid[3 * t + k]);
  EXPECT_TRUE((pipeline::TriangleSource{v.data(), side * side, shuffled.data(), tris}.scattered_vertices()));
  // A soup, one triangle and none: nothing to prefetch (and nothing read out of range).
  EXPECT_FALSE((pipeline::TriangleSource{v.data(), side * side, nullptr, side * side / 3}.scattered_vertices()));
  EXPECT_FALSE((pipeline::TriangleSource{v.data(), side * side, grid.data(), 1}.scattered_vertices()));
  EXPECT_FALSE((pipeline::TriangleSource{v.data(), side * side, grid.data(), 0}.scattered_vertices()));
}

}  // namespace
}  // namespace hlbvh
