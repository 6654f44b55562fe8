// Stage 4, clusters: runs of equal top `cluster_bits` of the sorted codes. Flag the run heads,
// scan, compact: the seed's "compression" of segments into cluster ranges.
#pragma once

#include "pipeline/build_state.hpp"

namespace hlbvh::pipeline {

template <class B, class Key>
void find_clusters(B& be, BuildState<B, Key>& s) {
  const std::uint32_t n = s.n;
  const Key* codes = s.codes.data();
  const int shift = s.params.morton_bits - s.params.cluster_bits;
  const bool one_cluster = s.params.cluster_bits == 0;  // avoids a shift by the key width

  // Step: flag the run heads; the same pass counts how often 30 (or 63) bits fail to tell
  // neighbours apart (a statistic of the build).
  auto head = be.template alloc<std::uint32_t>(n);
  std::uint32_t* h = head.data();
  s.equal_neighbours = be.reduce(
      n, 0u,
      [=] HLBVH_LAMBDA(std::uint32_t i) {
        h[i] = (i == 0 || (!one_cluster && (codes[i] >> shift) != (codes[i - 1] >> shift))) ? 1u : 0u;
        return i > 0 && codes[i] == codes[i - 1] ? 1u : 0u;
      },
      [] HLBVH_LAMBDA(std::uint32_t a, std::uint32_t b) { return a + b; });
  // Step: scan and compact the heads into cluster ranges.
  auto rank = be.template alloc<std::uint32_t>(n);
  s.num_clusters = be.exclusive_scan(h, rank.data(), n);
  s.cluster_begin = be.template alloc<std::uint32_t>(s.num_clusters + 1);
  std::uint32_t* cb = s.cluster_begin.data();
  const std::uint32_t* rk = rank.data();
  be.for_each(n, [=] HLBVH_LAMBDA(std::uint32_t i) {
    if (h[i]) cb[rk[i]] = i;
  });
  be.write(cb + s.num_clusters, n);
}

}  // namespace hlbvh::pipeline
