// Radix sorting of indexed items for the CPU backend: a parallel LSD sort, a parallel
// most-significant-digit partition, and a sort of a few thousand items in cache.
//
// An item is 64 bits: its sort key in the high word, an index (any payload) in the low word.
// The pass that makes the items also counts the first digit and finds which key bits vary, so
// a pass whose digit is the same for every item is skipped without a look; the last pass
// scatters straight to the caller. Passes of at most 11 bits. Stable, with blocks fixed by n,
// so the result is the same for every thread count.
#pragma once

#include <algorithm>
#include <cstdint>
#include <vector>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include "backend/cpu/memory.hpp"
#include "core/bits.hpp"

namespace hlbvh::cpu {

/// Sorts the items make(0), ..., make(n - 1) stably by the `bits` low bits of their high word
/// (the bits above are carried, not sorted on) and hands the k-th of the result to put(k, item),
/// once for every k, from any thread.
template <class Make, class Put>
void radix_sort_items(std::uint32_t n, int bits, Make make, Put put, MemoryCounter* mem) {
  if (n == 0) return;
  constexpr int kMaxPasses = 3;  // 32 bits of key at most
  const int passes = std::clamp((bits + 10) / 11, 0, kMaxPasses);
  const int digit_bits = passes > 0 ? (bits + passes - 1) / passes : 0;
  const std::uint32_t buckets = 1u << digit_bits;
  int shift[kMaxPasses] = {32, 32, 32};
  std::uint32_t mask[kMaxPasses];
  for (int p = 0; p < passes; ++p) {
    shift[p] = 32 + p * digit_bits;
    mask[p] = (1u << std::min(digit_bits, bits - p * digit_bits)) - 1;  // a narrower last digit
  }

  const std::uint32_t block_size = 1u << 14;  // enough blocks to balance the threads
  const std::uint32_t blocks = std::clamp<std::uint32_t>((n + block_size - 1) / block_size, 1, 256);
  const std::uint32_t per_block = (n + blocks - 1) / blocks;
  std::vector<std::uint32_t> hist(static_cast<std::size_t>(blocks) * buckets, 0u);
  auto block_end = [&](std::uint32_t blk) { return std::min(n, (blk + 1) * per_block); };

  // Step: the items, the first pass's digit counts per block, and which key bits vary (where
  // the OR and the AND of all keys differ), in one pass.
  Buffer<std::uint64_t> buf_a(n, mem);
  std::uint64_t* a = buf_a.data();
  std::vector<std::uint64_t> any(blocks, 0u), all(blocks, ~0ull);
  tbb::parallel_for(std::uint32_t{0}, blocks, [&](std::uint32_t blk) {
    std::uint32_t* h = hist.data() + static_cast<std::size_t>(blk) * buckets;
    std::uint64_t o = 0, x = ~0ull;
    // Locals, not captures: the counter stores could alias them and force a reload per item.
    const std::uint32_t end = block_end(blk);
    const int sh = shift[0];
    const std::uint32_t mk = passes > 0 ? mask[0] : 0u;
    for (std::uint32_t i = blk * per_block; i < end; ++i) {
      const std::uint64_t it = make(i);
      a[i] = it;
      o |= it;
      x &= it;
      ++h[(it >> sh) & mk];
    }
    any[blk] = o;
    all[blk] = x;
  });
  std::uint64_t or_all = 0, and_all = ~0ull;
  for (std::uint32_t blk = 0; blk < blocks; ++blk) {
    or_all |= any[blk];
    and_all &= all[blk];
  }
  const std::uint64_t varying = or_all ^ and_all;
  int todo[kMaxPasses];
  int ntodo = 0;
  for (int p = 0; p < passes; ++p)
    if ((varying >> shift[p]) & mask[p]) todo[ntodo++] = p;  // a pass whose digit varies

  if (ntodo == 0) {
    tbb::parallel_for(tbb::blocked_range<std::uint32_t>(0, n, block_size), [&](const auto& r) {
      for (std::uint32_t i = r.begin(); i != r.end(); ++i) put(i, a[i]);
    });
    return;
  }
  Buffer<std::uint64_t> buf_b(ntodo > 1 ? n : 0, mem);
  std::uint64_t* src = a;
  std::uint64_t* dst = buf_b.data();
  for (int q = 0; q < ntodo; ++q) {
    const int p = todo[q];
    // Step: the digit counts of this pass per block (the first pass has them), then the
    // offsets: digit-major, then block, so that the pass is stable.
    if (p != 0) {
      tbb::parallel_for(std::uint32_t{0}, blocks, [&](std::uint32_t blk) {
        std::uint32_t* h = hist.data() + static_cast<std::size_t>(blk) * buckets;
        std::fill(h, h + buckets, 0u);
        const std::uint64_t* in = src;
        const std::uint32_t end = block_end(blk);
        const int sh = shift[p];
        const std::uint32_t mk = mask[p];
        for (std::uint32_t i = blk * per_block; i < end; ++i) ++h[(in[i] >> sh) & mk];
      });
    }
    std::uint32_t sum = 0;
    for (std::uint32_t d = 0; d < buckets; ++d) {
      for (std::uint32_t blk = 0; blk < blocks; ++blk) {
        std::uint32_t& h = hist[static_cast<std::size_t>(blk) * buckets + d];
        const std::uint32_t c = h;
        h = sum;
        sum += c;
      }
    }
    // Step: the scatter, to the other buffer or, in the last pass, to the caller.
    auto scatter = [&](auto store) {
      tbb::parallel_for(std::uint32_t{0}, blocks, [&](std::uint32_t blk) {
        std::uint32_t* off = hist.data() + static_cast<std::size_t>(blk) * buckets;
        const std::uint64_t* in = src;
        const std::uint32_t end = block_end(blk);
        const int sh = shift[p];
        const std::uint32_t mk = mask[p];
        for (std::uint32_t i = blk * per_block; i < end; ++i) {
          const std::uint64_t it = in[i];
          store(off[(it >> sh) & mk]++, it);
        }
      });
    };
    if (q == ntodo - 1) {
      scatter(put);
    } else {
      scatter([dst](std::uint32_t k, std::uint64_t it) { dst[k] = it; });
      std::swap(src, dst);
    }
  }
}

/// Scatters the items make(0), ..., make(n - 1) stably into dst[0, n) by the digit
/// (item >> shift) & (2^digit_bits - 1): one most-significant-digit pass. `make` is called twice
/// per item (counting, then scattering), so it should be cheap. Returns where each digit's
/// bucket starts in dst (2^digit_bits + 1 entries, the last one n).
template <class Make>
std::vector<std::uint32_t> partition_items(std::uint32_t n, int shift, int digit_bits, Make make, std::uint64_t* dst) {
  const std::uint32_t buckets = 1u << digit_bits;
  const std::uint32_t mask = buckets - 1;
  const std::uint32_t block_size = 1u << 14;
  const std::uint32_t blocks = std::clamp<std::uint32_t>((n + block_size - 1) / block_size, 1, 256);
  const std::uint32_t per_block = (n + blocks - 1) / blocks;
  auto block_end = [&](std::uint32_t blk) { return std::min(n, (blk + 1) * per_block); };
  std::vector<std::uint32_t> hist(static_cast<std::size_t>(blocks) * buckets, 0u);
  tbb::parallel_for(std::uint32_t{0}, blocks, [&](std::uint32_t blk) {
    std::uint32_t* h = hist.data() + static_cast<std::size_t>(blk) * buckets;
    const std::uint32_t end = block_end(blk);
    for (std::uint32_t i = blk * per_block; i < end; ++i) ++h[(make(i) >> shift) & mask];
  });
  std::vector<std::uint32_t> start(buckets + 1);
  std::uint32_t sum = 0;
  for (std::uint32_t d = 0; d < buckets; ++d) {
    start[d] = sum;
    for (std::uint32_t blk = 0; blk < blocks; ++blk) {
      std::uint32_t& h = hist[static_cast<std::size_t>(blk) * buckets + d];
      const std::uint32_t c = h;
      h = sum;
      sum += c;
    }
  }
  start[buckets] = sum;
  tbb::parallel_for(std::uint32_t{0}, blocks, [&](std::uint32_t blk) {
    std::uint32_t* off = hist.data() + static_cast<std::size_t>(blk) * buckets;
    const std::uint32_t end = block_end(blk);
    for (std::uint32_t i = blk * per_block; i < end; ++i) {
      const std::uint64_t it = make(i);
      dst[off[(it >> shift) & mask]++] = it;
    }
  });
  return start;
}

/// Sorts a[0, m) ascending in cache, with spare[0, m) as the other buffer: insertion for a few
/// items, else LSD passes over the bits that vary among them, digits sized to m. Items are
/// unique when an index rides in the low word, so ascending order is the stable order by key.
inline void sort_items_in_cache(std::uint64_t* a, std::uint64_t* spare, std::uint32_t m) {
  constexpr std::uint32_t kInsertionItems = 16;
  if (m <= kInsertionItems) {
    core::insertion_sort(a, m);
    return;
  }
  std::uint64_t o = 0, x = ~0ull;
  for (std::uint32_t j = 0; j < m; ++j) {
    o |= a[j];
    x &= a[j];
  }
  const std::uint64_t varying = (o ^ x) >> 32;  // key bits only: the low word is the index
  if (varying == 0) return;                     // equal keys: already in index order
  const int lo = __builtin_ctzll(varying), hi = 64 - __builtin_clzll(varying);
  int digit = 4;
  while (digit < 11 && (1u << digit) < m) ++digit;
  const int passes = (hi - lo + digit - 1) / digit;
  digit = (hi - lo + passes - 1) / passes;
  std::uint32_t count[1u << 11];
  std::uint64_t* src = a;
  std::uint64_t* dst = spare;
  for (int p = 0; p < passes; ++p) {
    const int shift = 32 + lo + p * digit;
    const std::uint32_t mask = (1u << digit) - 1;
    if (((varying >> (lo + p * digit)) & mask) == 0) continue;
    std::fill(count, count + mask + 1, 0u);
    for (std::uint32_t j = 0; j < m; ++j) ++count[(src[j] >> shift) & mask];
    std::uint32_t sum = 0;
    for (std::uint32_t d = 0; d <= mask; ++d) {
      const std::uint32_t c = count[d];
      count[d] = sum;
      sum += c;
    }
    for (std::uint32_t j = 0; j < m; ++j) dst[count[(src[j] >> shift) & mask]++] = src[j];
    std::swap(src, dst);
  }
  if (src != a) std::copy(src, src + m, a);
}

}  // namespace hlbvh::cpu
