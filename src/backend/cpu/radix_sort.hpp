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

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include "backend/cpu/memory.hpp"
#include "core/bits.hpp"

namespace hlbvh::cpu {

namespace detail {

/// Calls f(i, 0) for the items of [b, m) and f(i, 1) for those of [m, e), m = b + (e - b) / 2
/// (the odd item belongs to the second half), an item of each half in turn and each half in
/// increasing order. The passes that count or scatter by a digit give each half counters of
/// its own: neighbouring items often share a digit (the input follows the mesh, Morton order
/// the space), and with one counter per digit each increment waited for the previous item's
/// store; two halves make two independent chains, and the order stays stable. Unrolled eight
/// times: GCC kept the loops' bounds on the stack and reloaded them every item (the sort of
/// the robot's codes 3.7 -> 3.0 ms at one thread, docs/PERFORMANCE.md, change 102).
template <class F>
inline void interleave_halves(std::uint32_t b, std::uint32_t e, F&& f) {
  const std::uint32_t m = b + (e - b) / 2, half = m - b;
  #pragma GCC unroll 8
  for (std::uint32_t j = 0; j < half; ++j) {
    f(b + j, 0);
    f(m + j, 1);
  }
  if (m + half < e) f(e - 1, 1);
}

/// The blocks a pass splits n items into, fixed by n so that the result does not depend on the
/// thread count. Each block is two halves (interleave_halves), each with its own digit counts
/// (then offsets) in `hist`: rows in item order, so the passes stay stable.
struct RadixBlocks {
  std::uint32_t n, count, per_block, buckets;
  std::vector<std::uint32_t> hist;  // 2 * count rows of `buckets`: block blk's halves are rows 2 blk, 2 blk + 1

  RadixBlocks(std::uint32_t items, int digit_bits)
      : n(items),
        count(std::clamp<std::uint32_t>((items + (1u << 15) - 1) >> 15, 1, 256)),  // blocks of ~32K, halves of ~16K
        per_block((items + count - 1) / count),
        buckets(1u << digit_bits),
        hist(2 * static_cast<std::size_t>(count) * buckets, 0u) {}
  [[nodiscard]] std::uint32_t begin(std::uint32_t blk) const { return std::min(n, blk * per_block); }
  [[nodiscard]] std::uint32_t end(std::uint32_t blk) const { return std::min(n, (blk + 1) * per_block); }
  /// The counts of row r (half r % 2 of block r / 2).
  std::uint32_t* counts(std::uint32_t r) { return hist.data() + static_cast<std::size_t>(r) * buckets; }

  /// Calls f(i, row counts) for every item of block blk, the two halves' items in turn.
  template <class F>
  void for_halves(std::uint32_t blk, F&& f) {
    // Locals: the count stores could alias the members and force a reload per item.
    std::uint32_t* const rows[2] = {counts(2 * blk), counts(2 * blk + 1)};
    interleave_halves(begin(blk), end(blk), [&](std::uint32_t i, int side) { f(i, rows[side]); });
  }

  /// Each half's counts of the digit (item_at(i) >> shift) & mask.
  template <class ItemAt>
  void count_digits(int shift, std::uint32_t mask, ItemAt item_at) {
    tbb::parallel_for(std::uint32_t{0}, count, [&](std::uint32_t blk) {
      std::fill(counts(2 * blk), counts(2 * blk + 2), 0u);
      for_halves(blk, [&](std::uint32_t i, std::uint32_t* h) { ++h[(item_at(i) >> shift) & mask]; });
    });
  }
  /// The counts become offsets: digit-major, then row (half block) in item order, so that the
  /// pass is stable. `start`, when given, receives where each digit begins (buckets + 1
  /// entries). Three sweeps along the rows (each digit's total, the totals' prefix, each row's
  /// offsets from it) rather than one walk down the columns, whose counts lie a row apart (8 KB
  /// for 11-bit digits: a cache line each, all in one cache set); that walk, which one thread
  /// runs, was an eighth of a partition pass (docs/PERFORMANCE.md, change 96).
  void offsets(std::uint32_t* start = nullptr) {
    std::vector<std::uint32_t> base(buckets, 0u);
    for (std::uint32_t r = 0; r < 2 * count; ++r) {
      const std::uint32_t* h = counts(r);
      for (std::uint32_t d = 0; d < buckets; ++d) base[d] += h[d];
    }
    std::uint32_t sum = 0;
    for (std::uint32_t d = 0; d < buckets; ++d) {
      if (start) start[d] = sum;
      const std::uint32_t c = base[d];
      base[d] = sum;
      sum += c;
    }
    if (start) start[buckets] = sum;
    for (std::uint32_t r = 0; r < 2 * count; ++r) {
      std::uint32_t* h = counts(r);
      for (std::uint32_t d = 0; d < buckets; ++d) {
        const std::uint32_t c = h[d];
        h[d] = base[d];
        base[d] += c;
      }
    }
  }
  /// Hands every item to store(position, item) at its digit's next offset in its half.
  template <class ItemAt, class Store>
  void scatter(int shift, std::uint32_t mask, ItemAt item_at, Store store) {
    tbb::parallel_for(std::uint32_t{0}, count, [&](std::uint32_t blk) {
      for_halves(blk, [&](std::uint32_t i, std::uint32_t* off) {
        const std::uint64_t it = item_at(i);
        store(off[(it >> shift) & mask]++, it);
      });
    });
  }
};

}  // namespace detail

/// Sorts the items make(0), ..., make(n - 1) stably by the `bits` low bits of their high word
/// (the bits above are carried, not sorted on) and hands the k-th of the result to put(k, item),
/// once for every k, from any thread.
template <class Make, class Put>
void radix_sort_items(std::uint32_t n, int bits, Make make, Put put, MemoryCounter* mem) {
  if (n == 0) return;
  constexpr int kMaxPasses = 3;  // 32 bits of key at most
  const int passes = std::clamp((bits + 10) / 11, 0, kMaxPasses);
  const int digit_bits = passes > 0 ? (bits + passes - 1) / passes : 0;
  int shift[kMaxPasses] = {32, 32, 32};
  std::uint32_t mask[kMaxPasses];
  for (int p = 0; p < passes; ++p) {
    shift[p] = 32 + p * digit_bits;
    mask[p] = (1u << std::min(digit_bits, bits - p * digit_bits)) - 1;  // a narrower last digit
  }
  detail::RadixBlocks blocks(n, digit_bits);

  // Step: the items, the first pass's digit counts per half block, and which key bits vary (where
  // the OR and the AND of all keys differ), in one pass.
  Buffer<std::uint64_t> buf_a(n, mem);
  std::uint64_t* a = buf_a.data();
  std::vector<std::uint64_t> any(blocks.count, 0u), all(blocks.count, ~0ull);
  tbb::parallel_for(std::uint32_t{0}, blocks.count, [&](std::uint32_t blk) {
    std::uint64_t o = 0, x = ~0ull;
    // Locals, not captures: the counter stores could alias them and force a reload per item.
    const int sh = shift[0];
    const std::uint32_t mk = passes > 0 ? mask[0] : 0u;
    blocks.for_halves(blk, [&](std::uint32_t i, std::uint32_t* h) {
      const std::uint64_t it = make(i);
      a[i] = it;
      o |= it;
      x &= it;
      ++h[(it >> sh) & mk];
    });
    any[blk] = o;
    all[blk] = x;
  });
  std::uint64_t or_all = 0, and_all = ~0ull;
  for (std::uint32_t blk = 0; blk < blocks.count; ++blk) {
    or_all |= any[blk];
    and_all &= all[blk];
  }
  const std::uint64_t varying = or_all ^ and_all;
  int todo[kMaxPasses];
  int ntodo = 0;
  for (int p = 0; p < passes; ++p)
    if ((varying >> shift[p]) & mask[p]) todo[ntodo++] = p;  // a pass whose digit varies

  if (ntodo == 0) {
    tbb::parallel_for(tbb::blocked_range<std::uint32_t>(0, n, 1u << 14), [&](const auto& r) {
      for (std::uint32_t i = r.begin(); i != r.end(); ++i) put(i, a[i]);
    });
    return;
  }
  Buffer<std::uint64_t> buf_b(ntodo > 1 ? n : 0, mem);
  std::uint64_t* src = a;
  std::uint64_t* dst = buf_b.data();
  for (int q = 0; q < ntodo; ++q) {
    const int p = todo[q];
    const std::uint64_t* in = src;
    auto item_at = [in](std::uint32_t i) { return in[i]; };
    // Step: the digit counts of this pass per half block (the first pass has them), the offsets,
    // then the scatter, to the other buffer or, in the last pass, to the caller.
    if (p != 0) blocks.count_digits(shift[p], mask[p], item_at);
    blocks.offsets();
    if (q == ntodo - 1) {
      blocks.scatter(shift[p], mask[p], item_at, put);
    } else {
      blocks.scatter(shift[p], mask[p], item_at, [dst](std::uint32_t k, std::uint64_t it) { dst[k] = it; });
      std::swap(src, dst);
    }
  }
}

/// Scatters the items make(0), ..., make(n - 1) stably into dst[0, n) by the digit
/// (item >> shift) & (2^digit_bits - 1): one most-significant-digit pass. The counting pass
/// reads digit_at(i) >> digit_shift under the same mask, which must be item i's digit: a
/// shorter form than the whole item, whose parts the compiler cannot drop; the scatter calls
/// `make` once per item. Returns where each digit's bucket starts in dst (2^digit_bits + 1
/// entries, the last one n).
template <class Make, class DigitAt>
std::vector<std::uint32_t> partition_items(std::uint32_t n, int shift, int digit_bits, Make make, std::uint64_t* dst,
                                           DigitAt digit_at, int digit_shift) {
  detail::RadixBlocks blocks(n, digit_bits);
  const std::uint32_t mask = blocks.buckets - 1;
  blocks.count_digits(digit_shift, mask, digit_at);
  std::vector<std::uint32_t> start(blocks.buckets + 1);
  blocks.offsets(start.data());
  blocks.scatter(shift, mask, make, [dst](std::uint32_t k, std::uint64_t it) { dst[k] = it; });
  return start;
}

/// partition_items counting the digits from the items themselves (`make` runs twice per
/// item, so it should be cheap).
template <class Make>
std::vector<std::uint32_t> partition_items(std::uint32_t n, int shift, int digit_bits, Make make, std::uint64_t* dst) {
  return partition_items(n, shift, digit_bits, make, dst, make, shift);
}

/// Zeroes the counters c[0, n) in place, rounded up to a multiple of 4 (the caller's arrays
/// have room): std::fill became a call to memset for every pass of every bucket below, a few
/// hundred bytes each (1.6% of the robot's instructions in memset, 0.4% after).
inline void zero_counters(std::uint32_t* c, std::uint32_t n) {
#if defined(__SSE2__)
  for (std::uint32_t d = 0; d < n; d += 4) _mm_storeu_si128(reinterpret_cast<__m128i*>(c + d), _mm_setzero_si128());
#else
  std::fill(c, c + n, 0u);
#endif
}

/// The two halves' counts of sort_items_in_cache become their offsets: digit d of the first
/// half starts after every item of the lower digits, the second half's after the first's.
/// Four digits at a time on the host (an in-register prefix sum), where the scalar loop over
/// the digits of a pass of ~100 items cost about as much as the pass's counting (the robot's
/// in-cache passes have 128 digits for buckets of ~90 items). The arrays have room for
/// `buckets` rounded up to 4, zeroed past it (zero_counters), so the last group reads zeros.
inline void halves_offsets(std::uint32_t* first, std::uint32_t* second, std::uint32_t buckets) {
#if defined(__SSE2__)
  __m128i sum = _mm_setzero_si128();  // every lane: the items of the digits so far
  for (std::uint32_t d = 0; d < buckets; d += 4) {
    const __m128i c0 = _mm_loadu_si128(reinterpret_cast<const __m128i*>(first + d));
    const __m128i c1 = _mm_loadu_si128(reinterpret_cast<const __m128i*>(second + d));
    const __m128i both = _mm_add_epi32(c0, c1);
    __m128i upto = _mm_add_epi32(both, _mm_slli_si128(both, 4));  // inclusive prefix of the four
    upto = _mm_add_epi32(upto, _mm_slli_si128(upto, 8));
    const __m128i start = _mm_add_epi32(sum, _mm_sub_epi32(upto, both));
    _mm_storeu_si128(reinterpret_cast<__m128i*>(first + d), start);
    _mm_storeu_si128(reinterpret_cast<__m128i*>(second + d), _mm_add_epi32(start, c0));
    sum = _mm_add_epi32(sum, _mm_shuffle_epi32(upto, _MM_SHUFFLE(3, 3, 3, 3)));
  }
#else
  std::uint32_t sum = 0;
  for (std::uint32_t d = 0; d < buckets; ++d) {
    const std::uint32_t c0 = first[d], c1 = second[d];
    first[d] = sum;
    second[d] = sum + c0;
    sum += c0 + c1;
  }
#endif
}

/// Sorts a[0, m) ascending in cache, with spare[0, m) as the other buffer, and returns where
/// the sorted items lie (a or spare: an odd number of passes ends in spare, and copying them
/// back cost a twelfth of the passes; docs/PERFORMANCE.md, change 103). Insertion for a few
/// items, else LSD passes over the bits that vary among them, digits sized to m. Items are
/// unique when an index rides in the low word, so ascending order is the stable order by key.
///
/// Each pass counts and scatters the two halves of its items in turn (interleave_halves), the
/// second half from its own counters and offsets, after the first half's items of each digit.
/// Always inlined into the bucket loop, as GCC did until its passes took interleave_halves
/// (out of line: +0.2% of the robot's instructions).
[[nodiscard, gnu::always_inline]] inline const std::uint64_t* sort_items_in_cache(std::uint64_t* a,
                                                                                  std::uint64_t* spare,
                                                                                  std::uint32_t m) {
  constexpr std::uint32_t kInsertionItems = 16;
  constexpr int kMaxDigit = 11;
  if (m <= kInsertionItems) {
    core::insertion_sort(a, m);
    return a;
  }
  std::uint64_t o = 0, x = ~0ull;
  for (std::uint32_t j = 0; j < m; ++j) {
    o |= a[j];
    x &= a[j];
  }
  const std::uint64_t varying = (o ^ x) >> 32;  // key bits only: the low word is the index
  if (varying == 0) return a;                   // equal keys: already in index order
  const int lo = __builtin_ctzll(varying), hi = 64 - __builtin_clzll(varying);
  int digit = 4;
  while (digit < kMaxDigit && (1u << digit) < m) ++digit;
  const int passes = (hi - lo + digit - 1) / digit;
  digit = (hi - lo + passes - 1) / passes;
  const std::uint32_t buckets = 1u << digit, mask = buckets - 1;
  std::uint32_t first[1u << kMaxDigit], second[1u << kMaxDigit];
  std::uint64_t* src = a;
  std::uint64_t* dst = spare;
  for (int p = 0; p < passes; ++p) {
    if (((varying >> (lo + p * digit)) & mask) == 0) continue;
    const int shift = 32 + lo + p * digit;
    const std::uint64_t* s = src;  // locals: the counter stores could alias captured pointers
    std::uint64_t* t = dst;
    zero_counters(first, buckets);  // fewer than 4 buckets (a few varying bits): 4 zeroed, inside the arrays
    zero_counters(second, buckets);
    detail::interleave_halves(0, m, [&](std::uint32_t j, int side) { ++(side ? second : first)[(s[j] >> shift) & mask]; });
    halves_offsets(first, second, buckets);
    detail::interleave_halves(0, m, [&](std::uint32_t j, int side) {
      const std::uint64_t it = s[j];
      t[(side ? second : first)[(it >> shift) & mask]++] = it;
    });
    std::swap(src, dst);
  }
  return src;
}

}  // namespace hlbvh::cpu
