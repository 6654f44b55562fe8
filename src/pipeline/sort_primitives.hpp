// Stage 3, sort: the codes over the bits in use, with the primitive each came from, then the
// primitive boxes gathered into sorted order so that every later stage reads them sequentially.
#pragma once

#include "core/prefetch.hpp"
#include "pipeline/build_state.hpp"

namespace hlbvh::pipeline {

template <class B, class Key>
void sort_primitives(B& be, BuildState<B, Key>& s) {
  s.sorted = be.template alloc<std::uint32_t>(s.n);
  be.sort_codes(s.codes, s.sorted, s.n, s.params.morton_bits);
  s.sorted_boxes = be.template alloc<core::Aabb>(s.n);
  const core::Aabb* bx = s.boxes.data();
  const std::uint32_t* ids = s.sorted.data();
  core::Aabb* out = s.sorted_boxes.data();
  const std::uint32_t n = s.n;
  be.for_each(s.n, [=] HLBVH_LAMBDA(std::uint32_t k) {
    // The boxes are in input order, so these reads jump: on the host, start one 32 items ahead
    // (core::prefetch does nothing on a device). Not under `#if !__CUDA_ARCH__`: a device
    // lambda must capture the same variables in nvcc's host and device passes, and `n` used on
    // the host side only gave the host a lambda type with no kernel, so its launch was empty.
    if (k + 32 < n) core::prefetch(bx + ids[k + 32]);
    out[k] = bx[ids[k]];
  });
  s.boxes.reset();
}

}  // namespace hlbvh::pipeline
