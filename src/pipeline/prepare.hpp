// Stage 1, prepare: primitive boxes, exclusion of invalid primitives, scene and centroid bounds.
#pragma once

#include <cstdint>

#include "core/atomics.hpp"
#include "core/refs.hpp"
#include "pipeline/build_state.hpp"

namespace hlbvh::pipeline {

struct SceneBounds {
  core::Aabb box;
  core::Aabb cbox;
};

/// Returns the first primitive with an index out of range, or kInvalid. Primitives with a
/// non-finite coordinate (or an inverted box) are excluded; -0 becomes +0 so bounds are exact.
template <class B, class Key, class Src>
std::uint32_t prepare(B& be, const Src& src, BuildState<B, Key>& s) {
  const std::uint32_t m = src.count;
  s.input_count = m;
  auto boxes = be.template alloc<core::Aabb>(m);
  auto valid = be.template alloc<std::uint32_t>(m);
  auto first_bad = be.template alloc<std::uint32_t>(1);
  be.write(first_bad.data(), core::kInvalid);
  core::Aabb* bx = boxes.data();
  std::uint32_t* ok = valid.data();
  std::uint32_t* bad = first_bad.data();

  // Step: one box per primitive, with its validity.
  be.for_each(m, [=] HLBVH_LAMBDA(std::uint32_t i) {
    if (!src.indices_ok(i)) {
      core::atomic_min(bad, i);
      ok[i] = 0;
      return;
    }
    core::Aabb b;
    const bool finite = src.box(i, b);
    b.lo = {core::canonical_zero(b.lo.x), core::canonical_zero(b.lo.y), core::canonical_zero(b.lo.z)};
    b.hi = {core::canonical_zero(b.hi.x), core::canonical_zero(b.hi.y), core::canonical_zero(b.hi.z)};
    bx[i] = b;
    ok[i] = finite ? 1u : 0u;
  });
  const std::uint32_t bad_index = be.read(bad);
  if (bad_index != core::kInvalid) return bad_index;

  // Step: compact the valid primitives (skipped when none is excluded, the common case).
  auto slot = be.template alloc<std::uint32_t>(m);
  s.n = be.exclusive_scan(ok, slot.data(), m);
  if (s.n == m) {
    s.boxes = std::move(boxes);
  } else {
    s.boxes = be.template alloc<core::Aabb>(s.n);
    s.orig = be.template alloc<std::uint32_t>(s.n);
    core::Aabb* cb = s.boxes.data();
    std::uint32_t* orig = s.orig.data();
    const std::uint32_t* sl = slot.data();
    be.for_each(m, [=] HLBVH_LAMBDA(std::uint32_t i) {
      if (ok[i]) {
        cb[sl[i]] = bx[i];
        orig[sl[i]] = i;
      }
    });
  }

  // Step: scene bounds and centroid bounds in one reduction (min/max: exact in any order).
  const core::Aabb* vb = s.boxes.data();
  const SceneBounds bounds = be.reduce(
      s.n, SceneBounds{core::empty_box(), core::empty_box()},
      [=] HLBVH_LAMBDA(std::uint32_t i) {
        const core::Vec3 c = core::centroid(vb[i]);
        return SceneBounds{vb[i], {c, c}};
      },
      [] HLBVH_LAMBDA(const SceneBounds& a, const SceneBounds& b) {
        return SceneBounds{core::merge(a.box, b.box), core::merge(a.cbox, b.cbox)};
      });
  s.scene = bounds.box;
  s.centroid_bounds = bounds.cbox;
  s.area_scale = core::make_area_scale(bounds.box);
  return core::kInvalid;
}

}  // namespace hlbvh::pipeline
