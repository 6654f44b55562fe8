// The seed's spatial-median split: one binary search per task over sorted Morton codes.
#pragma once

#include <cstdint>

#include "core/bits.hpp"

namespace hlbvh::core {

/// First index in [begin, end) whose code has `bit` set. The codes of the range are sorted and
/// share every bit above `bit`, so those with the bit clear come first: log2(n) reads. The
/// search halves a window whose last candidate is always kept, with a select instead of a
/// branch: which half holds the split is a coin toss, and a mispredicted branch per step cost
/// more than the step.
template <class Key>
HLBVH_HD inline std::uint32_t find_bit_split(const Key* codes, std::uint32_t begin, std::uint32_t end,
                                             int bit) {
  if (begin >= end) return end;
  std::uint32_t base = begin, n = end - begin;
  while (n > 1) {
    const std::uint32_t half = n / 2;
    base = ((codes[base + half] >> bit) & 1u) ? base : base + half;
    n -= half;
  }
  return base + (((codes[base] >> bit) & 1u) ? 0u : 1u);
}

/// Where a range of sorted codes splits at the highest bit that separates it.
struct SplitChoice {
  std::uint32_t split;  // first index of the right child, strictly inside the range
  int next_bit;         // the bit the children continue from
  bool found;           // false when every code of the range is equal
};

/// For a range of n >= 2 primitives whose codes share every bit above `bit`. The first and the
/// last code differ exactly at the bits that separate the range, so the highest of them is found
/// in O(1); a bit that separates nothing makes no node, as in the seed.
template <class Key>
HLBVH_HD inline SplitChoice choose_bit_split(const Key* codes, std::uint32_t begin, std::uint32_t end) {
  const Key diff = codes[begin] ^ codes[end - 1];
  if (diff == 0) return {0u, -1, false};
  const int bit = highest_bit(diff);
  return {find_bit_split(codes, begin, end, bit), bit - 1, true};
}

}  // namespace hlbvh::core
