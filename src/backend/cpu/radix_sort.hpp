// Parallel LSD radix sort of (key, value) pairs for the CPU backend.
//
// Keys and values travel packed in one item so each pass scatters one stream; the first pass
// reads the separate arrays and the last writes them back. Only the bits below `end_bit` are
// sorted, in passes of at most 11 bits, and a pass whose digit is the same for every item is
// skipped. Stable, so the result is the same for every thread count.
#pragma once

#include <algorithm>
#include <cstdint>
#include <vector>

#include <tbb/parallel_for.h>

#include "backend/cpu/memory.hpp"

namespace hlbvh::cpu {

namespace detail {

template <class Key>
struct PackedItem;

template <>
struct PackedItem<std::uint32_t> {
  std::uint64_t bits;  // key in the high word, value in the low word
  static PackedItem make(std::uint32_t k, std::uint32_t v) { return {(std::uint64_t{k} << 32) | v}; }
  [[nodiscard]] std::uint32_t key() const { return static_cast<std::uint32_t>(bits >> 32); }
  [[nodiscard]] std::uint32_t value() const { return static_cast<std::uint32_t>(bits); }
};

template <>
struct PackedItem<std::uint64_t> {
  std::uint64_t k;
  std::uint32_t v;
  static PackedItem make(std::uint64_t key, std::uint32_t value) { return {key, value}; }
  [[nodiscard]] std::uint64_t key() const { return k; }
  [[nodiscard]] std::uint32_t value() const { return v; }
};

// Where the items of a pass are read from and written to.
template <class Key>
struct SplitArrays {
  Key* keys;
  std::uint32_t* vals;
  [[nodiscard]] PackedItem<Key> get(std::size_t i) const { return PackedItem<Key>::make(keys[i], vals[i]); }
  void put(std::size_t i, const PackedItem<Key>& it) const {
    keys[i] = it.key();
    vals[i] = it.value();
  }
};

template <class Key>
struct PackedArray {
  PackedItem<Key>* items;
  [[nodiscard]] PackedItem<Key> get(std::size_t i) const { return items[i]; }
  void put(std::size_t i, const PackedItem<Key>& it) const { items[i] = it; }
};

}  // namespace detail

/// Sorts by the key bits below end_bit; the order of keys equal in those bits is kept.
template <class Key>
void radix_sort_pairs(Key* keys, std::uint32_t* vals, std::uint32_t n, int end_bit, MemoryCounter* mem) {
  using Item = detail::PackedItem<Key>;
  if (n < 2 || end_bit <= 0) return;
  const int passes = (end_bit + 10) / 11;
  const int digit_bits = (end_bit + passes - 1) / passes;
  const std::uint32_t buckets = 1u << digit_bits;

  const std::uint32_t block_size = 1u << 14;  // enough blocks to balance the threads
  const std::uint32_t blocks = std::max<std::uint32_t>(1, std::min<std::uint32_t>(256, (n + block_size - 1) / block_size));
  const std::uint32_t per_block = (n + blocks - 1) / blocks;

  Buffer<Item> buf_a(n, mem), buf_b(n, mem);
  std::vector<std::uint32_t> hist(static_cast<std::size_t>(blocks) * buckets);

  const detail::SplitArrays<Key> split{keys, vals};
  const detail::PackedArray<Key> a{buf_a.data()}, b{buf_b.data()};
  enum class Where { split, a, b } where = Where::split;

  std::uint32_t mask = buckets - 1;  // narrowed for a last digit that would reach past end_bit
  auto run_pass = [&](const auto& src, const auto& dst, int shift) -> bool {
    tbb::parallel_for(std::uint32_t{0}, blocks, [&](std::uint32_t blk) {
      std::uint32_t* h = hist.data() + static_cast<std::size_t>(blk) * buckets;
      std::fill(h, h + buckets, 0u);
      const std::uint32_t end = std::min(n, (blk + 1) * per_block);
      for (std::uint32_t i = blk * per_block; i < end; ++i) ++h[(src.get(i).key() >> shift) & mask];
    });
    {
      // Every item has the same digit: the pass would move nothing.
      const std::uint32_t d0 = (src.get(0).key() >> shift) & mask;
      std::uint32_t total = 0;
      for (std::uint32_t blk = 0; blk < blocks; ++blk) total += hist[static_cast<std::size_t>(blk) * buckets + d0];
      if (total == n) return false;
    }
    // Exclusive offsets, digit-major then block: stable across blocks.
    std::uint32_t sum = 0;
    for (std::uint32_t d = 0; d < buckets; ++d) {
      for (std::uint32_t blk = 0; blk < blocks; ++blk) {
        std::uint32_t& h = hist[static_cast<std::size_t>(blk) * buckets + d];
        const std::uint32_t c = h;
        h = sum;
        sum += c;
      }
    }
    tbb::parallel_for(std::uint32_t{0}, blocks, [&](std::uint32_t blk) {
      std::uint32_t* off = hist.data() + static_cast<std::size_t>(blk) * buckets;
      const std::uint32_t end = std::min(n, (blk + 1) * per_block);
      for (std::uint32_t i = blk * per_block; i < end; ++i) {
        const Item it = src.get(i);
        dst.put(off[(it.key() >> shift) & mask]++, it);
      }
    });
    return true;
  };

  for (int p = 0; p < passes; ++p) {
    const int shift = p * digit_bits;
    if (end_bit - shift < digit_bits) mask = (1u << (end_bit - shift)) - 1;
    const bool last = p == passes - 1;
    switch (where) {
      case Where::split:
        if (last) {
          // Only the last digit varies: sort through a packed buffer and back.
          if (run_pass(split, a, shift)) where = Where::a;
        } else if (run_pass(split, a, shift)) {
          where = Where::a;
        }
        break;
      case Where::a:
        if (last ? run_pass(a, split, shift) : run_pass(a, b, shift)) where = last ? Where::split : Where::b;
        break;
      case Where::b:
        if (last ? run_pass(b, split, shift) : run_pass(b, a, shift)) where = last ? Where::split : Where::a;
        break;
    }
  }
  if (where != Where::split) {
    const auto& src = where == Where::a ? a : b;
    tbb::parallel_for(tbb::blocked_range<std::uint32_t>(0, n, 1u << 14), [&](const auto& r) {
      for (std::uint32_t i = r.begin(); i != r.end(); ++i) split.put(i, src.get(i));
    });
  }
}

}  // namespace hlbvh::cpu
