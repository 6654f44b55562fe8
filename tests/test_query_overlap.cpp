// overlaps(): CSR lists equal to brute-force sets, for triangle and box trees; the filtered form;
// NaN and inverted query boxes; errors.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <random>
#include <vector>

#include "hlbvh/hlbvh.hpp"
#include "hlbvh/query.hpp"
#include "support/scenes.hpp"

namespace hlbvh {
namespace {

// Query boxes around the scene: random centres and sizes from tiny to the whole scene, a few
// degenerate (points), inverted or NaN.
void query_boxes(const test::BoxSet& prims, int count, std::uint32_t seed, std::vector<float>& lo,
                 std::vector<float>& hi) {
  std::mt19937 gen(seed);
  float slo[3] = {-1, -1, -1}, shi[3] = {1, 1, 1};
  bool first = true;
  for (std::size_t i = 0; i < prims.count(); ++i) {
    bool ok = true;
    for (int k = 0; k < 3; ++k) ok = ok && std::isfinite(prims.lo[3 * i + k]) && std::isfinite(prims.hi[3 * i + k]);
    if (!ok) continue;
    for (int k = 0; k < 3; ++k) {
      slo[k] = first ? prims.lo[3 * i + k] : std::min(slo[k], prims.lo[3 * i + k]);
      shi[k] = first ? prims.hi[3 * i + k] : std::max(shi[k], prims.hi[3 * i + k]);
    }
    first = false;
  }
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  for (int i = 0; i < count; ++i) {
    const float size = std::pow(10.0f, -3.0f * u(gen));
    for (int k = 0; k < 3; ++k) {
      const float ext = shi[k] * 0.5f - slo[k] * 0.5f;
      const float c = slo[k] * 0.5f + shi[k] * 0.5f + (2.4f * u(gen) - 1.2f) * ext;
      const float h = size * ext * u(gen);
      lo.push_back(c - h);
      hi.push_back(i % 7 == 3 ? c - h : c + h);  // some flat ones
    }
    if (i % 23 == 5 && prims.count() > 0) {  // exactly a primitive's box: touching counts
      const std::size_t p = gen() % prims.count();
      for (int k = 0; k < 3; ++k) {
        lo[lo.size() - 3 + k] = prims.hi[3 * p + k];
        hi[hi.size() - 3 + k] = prims.hi[3 * p + k] + 1.0f;
      }
    }
    if (i % 31 == 7) std::swap(lo[lo.size() - 1], hi[hi.size() - 1]);  // inverted (or flat)
    if (i % 37 == 9) lo[lo.size() - 2] = std::numeric_limits<float>::quiet_NaN();
  }
}

std::vector<std::uint32_t> brute(const test::BoxSet& prims, const float* lo, const float* hi) {
  std::vector<std::uint32_t> out;
  for (std::size_t i = 0; i < prims.count(); ++i) {
    bool ok = true;
    for (int k = 0; k < 3; ++k) ok = ok && prims.lo[3 * i + k] <= hi[k] && lo[k] <= prims.hi[3 * i + k];
    if (ok) out.push_back(static_cast<std::uint32_t>(i));
  }
  return out;
}

// The valid primitives only (invalid ones are not in the tree).
test::BoxSet valid_boxes(const test::Scene& s) {
  test::BoxSet b = test::boxes_of(s);
  for (std::size_t t = 0; t < s.triangle_count(); ++t) {
    if (!s.valid(t)) b.lo[3 * t] = std::numeric_limits<float>::quiet_NaN();
  }
  return b;
}

void expect_csr_matches(const OverlapResult& r, const test::BoxSet& prims, const std::vector<float>& lo,
                        const std::vector<float>& hi, std::size_t& nonempty) {
  const std::size_t n = lo.size() / 3;
  ASSERT_EQ(r.offsets.size(), n + 1);
  ASSERT_EQ(r.offsets[0], 0u);
  ASSERT_EQ(r.offsets[n], r.prims.size());
  for (std::size_t q = 0; q < n; ++q) {
    ASSERT_LE(r.offsets[q], r.offsets[q + 1]);
    const std::vector<std::uint32_t> got(r.prims.begin() + static_cast<std::ptrdiff_t>(r.offsets[q]),
                                         r.prims.begin() + static_cast<std::ptrdiff_t>(r.offsets[q + 1]));
    ASSERT_EQ(got, brute(prims, &lo[3 * q], &hi[3 * q])) << "query " << q;
    nonempty += !got.empty();
  }
}

TEST(QueryOverlap, TrianglesMatchBruteForce) {
  std::size_t nonempty = 0, total = 0;
  std::uint32_t seed = 1;
  for (const test::Scene& s : test::property_scenes(300, 4242)) {
    SCOPED_TRACE(s.name);
    const test::BoxSet prims = valid_boxes(s);
    std::vector<float> lo, hi;
    query_boxes(prims, 30, ++seed, lo, hi);
    for (const Bvh& bvh : {build(s.view()), build_sweep(s.view())}) {
      expect_csr_matches(overlaps(bvh, s.view(), lo.data(), hi.data(), lo.size() / 3), prims, lo, hi, nonempty);
      if (HasFatalFailure()) return;
      total += lo.size() / 3;
    }
  }
  EXPECT_GT(nonempty, total / 4);
}

TEST(QueryOverlap, BoxesMatchBruteForce) {
  std::size_t nonempty = 0;
  for (const test::Scene& s : test::property_scenes(100, 17)) {
    SCOPED_TRACE(s.name);
    const test::BoxSet boxes = test::boxes_of(s, true, 3);  // with inverted boxes (excluded)
    const Bvh bvh = build_boxes(boxes.view());
    test::BoxSet valid = boxes;
    for (std::size_t i = 0; i < valid.count(); ++i) {
      bool ok = true;
      for (int k = 0; k < 3; ++k)
        ok = ok && std::isfinite(valid.lo[3 * i + k]) && std::isfinite(valid.hi[3 * i + k]) &&
             valid.lo[3 * i + k] <= valid.hi[3 * i + k];
      if (!ok) valid.lo[3 * i] = std::numeric_limits<float>::quiet_NaN();
    }
    std::vector<float> lo, hi;
    query_boxes(valid, 30, 5, lo, hi);
    expect_csr_matches(overlaps(bvh, boxes.view(), lo.data(), hi.data(), lo.size() / 3), valid, lo, hi, nonempty);
    if (HasFatalFailure()) return;
  }
  EXPECT_GT(nonempty, 300u);
}

TEST(QueryOverlap, FilteredSeesEveryCandidate) {
  const test::Scene s = test::uniform_scene(2000, 8);
  const test::BoxSet prims = valid_boxes(s);
  const Bvh bvh = build(s.view());
  std::vector<float> lo, hi;
  query_boxes(prims, 200, 3, lo, hi);
  // Keep the odd primitives whose box overlaps: the candidates must include all of them.
  const OverlapResult r =
      overlaps_filtered(bvh, lo.data(), hi.data(), lo.size() / 3, [&](std::size_t q, std::uint32_t p) {
        if (p % 2 == 0) return false;
        for (int k = 0; k < 3; ++k) {
          if (!(prims.lo[3 * p + k] <= hi[3 * q + k] && lo[3 * q + k] <= prims.hi[3 * p + k])) return false;
        }
        return true;
      });
  std::size_t nonempty = 0;
  for (std::size_t q = 0; q < lo.size() / 3; ++q) {
    std::vector<std::uint32_t> want;
    for (const std::uint32_t p : brute(prims, &lo[3 * q], &hi[3 * q]))
      if (p % 2 == 1) want.push_back(p);
    const std::vector<std::uint32_t> got(r.prims.begin() + static_cast<std::ptrdiff_t>(r.offsets[q]),
                                         r.prims.begin() + static_cast<std::ptrdiff_t>(r.offsets[q + 1]));
    ASSERT_EQ(got, want) << q;
    nonempty += !got.empty();
  }
  EXPECT_GT(nonempty, 50u);
}

// A triangle the arrays make invalid after the build (a NaN vertex in what the query reads)
// overlaps nothing, as rays and closest points never hit it; overlaps reported it from a box
// it did not check.
TEST(QueryOverlap, ATriangleMadeInvalidAfterTheBuildOverlapsNothing) {
  test::Scene s = test::uniform_scene(40, 5);
  ASSERT_FALSE(s.indexed);
  const Bvh bvh = build(s.view());
  const float lo[3] = {-1e30f, -1e30f, -1e30f}, hi[3] = {1e30f, 1e30f, 1e30f};
  ASSERT_EQ(overlaps(bvh, s.view(), lo, hi, 1).prims.size(), 40u);
  s.vertices[9 * 7 + 4] = std::numeric_limits<float>::quiet_NaN();  // triangle 7's second vertex
  const OverlapResult r = overlaps(bvh, s.view(), lo, hi, 1);
  EXPECT_EQ(r.prims.size(), 39u);
  EXPECT_EQ(std::count(r.prims.begin(), r.prims.end(), 7u), 0);
}

TEST(QueryOverlap, EmptyTreeAndErrors) {
  const test::Scene none = test::uniform_scene(0, 1);
  const Bvh empty = build(none.view());
  const float lo[3] = {-1, -1, -1}, hi[3] = {1, 1, 1};
  const OverlapResult r = overlaps(empty, none.view(), lo, hi, 1);
  EXPECT_EQ(r.offsets, (std::vector<std::size_t>{0, 0}));
  EXPECT_TRUE(r.prims.empty());
  const test::Scene s = test::uniform_scene(10, 1);
  const Bvh bvh = build(s.view());
  EXPECT_THROW((void)overlaps(bvh, test::uniform_scene(11, 1).view(), lo, hi, 1), InvalidInput);
  EXPECT_THROW((void)overlaps(bvh, s.view(), nullptr, hi, 1), InvalidInput);
  EXPECT_THROW((void)overlaps(bvh, test::boxes_of(test::uniform_scene(9, 1)).view(), lo, hi, 1), InvalidInput);
  EXPECT_NO_THROW((void)overlaps(bvh, test::boxes_of(s).view(), lo, hi, 1));
}

}  // namespace
}  // namespace hlbvh
