// Stage 2, morton: a code per valid primitive from its centroid in the centroid bounds (and its
// size class, when Options::size_bits asks for one).
#pragma once

#include "core/morton.hpp"
#include "pipeline/build_state.hpp"

namespace hlbvh::pipeline {

template <class B, class Key>
void compute_morton_codes(B& be, BuildState<B, Key>& s) {
  s.codes = be.template alloc<Key>(s.n);
  const core::MortonFrame frame = core::make_morton_frame(
      s.centroid_bounds, core::make_size_field(s.params.morton_bits, s.params.cluster_bits, s.params.size_bits));
  const core::Aabb* bx = s.boxes.data();
  Key* codes = s.codes.data();
  // Two loops rather than a test per code: plain codes (the default) pay nothing for the field.
  if (frame.size.bits == 0)
    be.for_each(s.n, [=] HLBVH_LAMBDA(std::uint32_t i) { codes[i] = core::morton_code_of_box<Key, false>(bx[i], frame); });
  else
    be.for_each(s.n, [=] HLBVH_LAMBDA(std::uint32_t i) { codes[i] = core::morton_code_of_box<Key, true>(bx[i], frame); });
}

}  // namespace hlbvh::pipeline
