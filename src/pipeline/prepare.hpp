// Stage 1, prepare: primitive boxes, exclusion of invalid primitives, scene and centroid bounds.
#pragma once

#include <cstdint>

#include "core/refs.hpp"
#include "core/sweep_box.hpp"
#include "pipeline/build_state.hpp"

namespace hlbvh::pipeline {

/// What one pass over the input learns: bounds of the valid boxes and of their centroids, how
/// many are valid, and the first primitive with an index out of range. Boxes are in the form of
/// the backend's `Sweep` (SSE registers on the host: a merge is two instructions).
template <class Box>
struct PrepareSummary {
  Box box;
  Box cbox;
  std::uint32_t valid;
  std::uint32_t first_bad;
};

template <class Sweep>
HLBVH_HD inline PrepareSummary<typename Sweep::Box> merge_summaries(const PrepareSummary<typename Sweep::Box>& a,
                                                                   const PrepareSummary<typename Sweep::Box>& b) {
  return {Sweep::merge(a.box, b.box), Sweep::merge(a.cbox, b.cbox), a.valid + b.valid,
          a.first_bad < b.first_bad ? a.first_bad : b.first_bad};
}

/// Returns the first primitive with an index out of range, or kInvalid. Primitives with a
/// non-finite coordinate (or an inverted box) are excluded; the sources make -0 +0 so bounds are exact.
template <class B, class Key, class Src>
std::uint32_t prepare(B& be, const Src& src, BuildState<B, Key>& s) {
  const std::uint32_t m = src.count;
  s.input_count = m;
  auto boxes = be.template alloc<core::Aabb>(m);
  auto valid = be.template alloc<std::uint32_t>(m);
  core::Aabb* bx = boxes.data();
  std::uint32_t* ok = valid.data();

  // Step: one pass writes each box and its validity and reduces the bounds (the backends run
  // the map exactly once per index, so it may write).
  using Sweep = typename B::Sweep;
  using Summary = PrepareSummary<typename Sweep::Box>;
  const Summary none{Sweep::empty(), Sweep::empty(), 0u, core::kInvalid};
  const Summary sum = be.reduce(
      m, none,
      [=] HLBVH_LAMBDA(std::uint32_t i) {
        Summary r = none;
        if (!src.indices_ok(i)) {
          ok[i] = 0;
          r.first_bad = i;
          return r;
        }
        typename Sweep::Box b;
        const bool finite = src.template box_as<Sweep>(i, bx[i], b);
        ok[i] = finite ? 1u : 0u;
        if (finite) r = {b, Sweep::centroid_point(b), 1u, core::kInvalid};
        return r;
      },
      [] HLBVH_LAMBDA(const Summary& a, const Summary& b) { return merge_summaries<Sweep>(a, b); });
  if (sum.first_bad != core::kInvalid) return sum.first_bad;

  // Step: compact the valid primitives (skipped when none is excluded, the common case).
  s.n = sum.valid;
  if (s.n == m) {
    s.boxes = std::move(boxes);
  } else {
    auto slot = be.template alloc<std::uint32_t>(m);
    be.exclusive_scan(ok, slot.data(), m);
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
  s.scene = Sweep::aabb(sum.box);
  s.centroid_bounds = Sweep::aabb(sum.cbox);
  s.area_scale = core::make_area_scale(s.scene);
  return core::kInvalid;
}

}  // namespace hlbvh::pipeline
