// Stage 4, clusters: runs of equal top bits of the sorted codes. Count the run heads, then
// compact them into cluster ranges (the seed's "compression" of segments: on a device flags, a
// scan and a scatter; on the CPU one pass over blocks that counts and gathers them,
// Backend::select_and_count). The key is the top
// `cluster_bits` (cells, and the size class when there is one), plus up to
// `extra_cluster_bits` more while the mean cluster is larger than kMeanClusterTarget.
#pragma once

#include <cstdint>

#include "pipeline/build_state.hpp"

namespace hlbvh::pipeline {

/// Clusters hold at most this many primitives on average, as far as the extra bits reach.
inline constexpr std::uint32_t kMeanClusterTarget = 24;

/// The top `bits` of a `key_bits`-bit key: two codes fall into different clusters when their
/// XOR has a bit of it set.
template <class Key>
HLBVH_HD inline Key top_bits_mask(int bits, int key_bits) {
  if (bits <= 0) return 0;
  const Key all = key_bits >= static_cast<int>(8 * sizeof(Key)) ? ~Key{0} : (Key{1} << key_bits) - 1;
  if (bits >= key_bits) return all;
  return all & ~((Key{1} << (key_bits - bits)) - 1);
}

template <class B, class Key>
void find_clusters(B& be, BuildState<B, Key>& s) {
  const std::uint32_t n = s.n;
  const Key* codes = s.codes.data();
  const int key_bits = s.params.morton_bits;
  const int base = s.params.cluster_bits;
  const int extra = s.params.extra_cluster_bits;
  const Key base_mask = top_bits_mask<Key>(base, key_bits);
  auto too_large = [n](std::uint32_t clusters) {
    return std::uint64_t{n} > std::uint64_t{kMeanClusterTarget} * clusters;
  };

  // Step: count the run heads of the base key and how often 30 (or 63) bits fail to tell
  // neighbours apart (a statistic of the build). Backends with a fused pass (the CPU's
  // select_and_count) also gather the heads in it, which serve unless extra bits are taken.
  auto head = [=] HLBVH_LAMBDA(std::uint32_t i) { return i == 0 || ((codes[i] ^ codes[i - 1]) & base_mask) != 0; };
  bool heads_gathered = false;
  if constexpr (requires { be.select_and_count(n, head, head, s.cluster_begin, 1u); }) {
    const auto r = be.select_and_count(
        n, head, [=](std::uint32_t i) { return i > 0 && codes[i] == codes[i - 1]; }, s.cluster_begin, 1u);
    s.num_clusters = r.selected;
    s.equal_neighbours = r.counted;
    heads_gathered = true;
  } else {
    const std::uint64_t counts = be.reduce(
        n - 1, std::uint64_t{0},
        [=] HLBVH_LAMBDA(std::uint32_t i) {
          const Key x = codes[i + 1] ^ codes[i];
          return ((x & base_mask) != 0 ? 1ull : 0ull) | (x == 0 ? 1ull << 32 : 0ull);
        },
        [] HLBVH_LAMBDA(std::uint64_t a, std::uint64_t b) { return a + b; });
    s.num_clusters = 1u + static_cast<std::uint32_t>(counts);
    s.equal_neighbours = static_cast<std::uint32_t>(counts >> 32);
  }
  int e = 0;

  // Step: where the clusters are too large on average, count the clusters of one bit more at a
  // time. The counts are exact, so every backend chooses the same key; meshes of small
  // clusters pay one comparison.
  if (extra > 0 && too_large(s.num_clusters)) {
    while (e < extra) {
      const Key lo_mask = top_bits_mask<Key>(base + e + 1, key_bits), hi_mask = top_bits_mask<Key>(base + e + 2, key_bits);
      const std::uint64_t pair = be.reduce(
          n - 1, std::uint64_t{0},
          [=] HLBVH_LAMBDA(std::uint32_t i) {
            const Key x = codes[i + 1] ^ codes[i];
            return ((x & lo_mask) != 0 ? 1ull : 0ull) | ((x & hi_mask) != 0 ? 1ull << 32 : 0ull);
          },
          [] HLBVH_LAMBDA(std::uint64_t a, std::uint64_t b) { return a + b; });
      ++e;
      s.num_clusters = 1u + static_cast<std::uint32_t>(pair);
      if (!too_large(s.num_clusters) || e == extra) break;
      ++e;
      s.num_clusters = 1u + static_cast<std::uint32_t>(pair >> 32);
      if (!too_large(s.num_clusters)) break;
    }
  }
  s.cluster_bits = base + e;

  // Step: compact the heads of the key chosen into cluster ranges (unless gathered already).
  if (!heads_gathered || e > 0) {
    const Key mask = top_bits_mask<Key>(base + e, key_bits);
    s.cluster_begin = be.template alloc<std::uint32_t>(s.num_clusters + 1);
    be.select_indices(
        n, [=] HLBVH_LAMBDA(std::uint32_t i) { return i == 0 || ((codes[i] ^ codes[i - 1]) & mask) != 0; },
        s.cluster_begin.data());
  }
  be.write(s.cluster_begin.data() + s.num_clusters, n);
}

}  // namespace hlbvh::pipeline
