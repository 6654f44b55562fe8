// Stage 4, clusters: runs of equal top bits of the sorted codes. Flag the run heads, scan,
// compact: the seed's "compression" of segments into cluster ranges. The key is the top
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
  auto head = be.template alloc<std::uint32_t>(n);
  auto rank = be.template alloc<std::uint32_t>(n);
  std::uint32_t* h = head.data();
  const Key base_mask = top_bits_mask<Key>(base, key_bits);
  auto too_large = [n](std::uint32_t clusters) {
    return std::uint64_t{n} > std::uint64_t{kMeanClusterTarget} * clusters;
  };

  // Step: flag the run heads of the base key and scan them; the same pass counts how often 30
  // (or 63) bits fail to tell neighbours apart (a statistic of the build).
  s.equal_neighbours = be.reduce(
      n, 0u,
      [=] HLBVH_LAMBDA(std::uint32_t i) {
        if (i == 0) {
          h[0] = 1u;
          return 0u;
        }
        const Key x = codes[i] ^ codes[i - 1];
        h[i] = (x & base_mask) != 0 ? 1u : 0u;
        return x == 0 ? 1u : 0u;
      },
      [] HLBVH_LAMBDA(std::uint32_t a, std::uint32_t b) { return a + b; });
  s.num_clusters = be.exclusive_scan(h, rank.data(), n);
  s.cluster_bits = base;

  // Step: where the clusters are too large on average, count the clusters of one bit more at a
  // time, then flag and scan the heads of the key chosen. The counts are exact, so every
  // backend chooses the same key; meshes of small clusters pay one comparison.
  if (extra > 0 && too_large(s.num_clusters)) {
    // Two keys per pass, each count in one half of a 64-bit sum (n < 2^32).
    int e = 0;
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
      if (!too_large(1u + static_cast<std::uint32_t>(pair)) || e == extra) break;
      ++e;
      if (!too_large(1u + static_cast<std::uint32_t>(pair >> 32))) break;
    }
    const Key mask = top_bits_mask<Key>(base + e, key_bits);
    be.for_each(n, [=] HLBVH_LAMBDA(std::uint32_t i) { h[i] = i == 0 || ((codes[i] ^ codes[i - 1]) & mask) != 0 ? 1u : 0u; });
    s.num_clusters = be.exclusive_scan(h, rank.data(), n);
    s.cluster_bits = base + e;
  }

  // Step: compact the heads into cluster ranges.
  s.cluster_begin = be.template alloc<std::uint32_t>(s.num_clusters + 1);
  std::uint32_t* cb = s.cluster_begin.data();
  const std::uint32_t* rk = rank.data();
  be.for_each(n, [=] HLBVH_LAMBDA(std::uint32_t i) {
    if (h[i]) cb[rk[i]] = i;
  });
  be.write(cb + s.num_clusters, n);
}

}  // namespace hlbvh::pipeline
