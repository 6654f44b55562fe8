// Parallel LSD radix sort of indexed items for the CPU backend.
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

}  // namespace hlbvh::cpu
