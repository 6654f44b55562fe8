// The CPU backend's sort of Morton codes: the stable order of the codes by their bits in use,
// as the sorted codes and the index each came from.
//
// Codes of up to 32 bits travel in one radix-sorted item with their index. Wider codes sort in
// two phases, at about the cost of 32-bit ones: phase 1 orders (the highest 32 bits in use,
// index) items by one most-significant-digit pass and then bucket by bucket in cache; phase 2
// sorts every run of equal high bits by the remaining low bits, reading the codes through the
// indices, while the bucket is in cache. Morton codes make the runs short (a few primitives per
// cell of a 2^10-per-axis grid) except where a scene's detail is far finer than its extent;
// short runs sort in cache, long ones by the parallel radix sort. Both phases are stable, so the
// result equals one stable sort over all the bits in use: the same as the device's radix sort.
#pragma once

#include <algorithm>
#include <cstdint>
#include <mutex>
#include <utility>
#include <vector>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include "backend/cpu/memory.hpp"
#include "backend/cpu/radix_sort.hpp"
#include "core/bits.hpp"

namespace hlbvh::cpu {

namespace detail {

/// Runs up to this long sort on the stack of the thread that finds them...
inline constexpr std::uint32_t kStackRun = 2048;
/// ... up to this long, in that thread's heap scratch; longer ones by the parallel sort.
inline constexpr std::uint32_t kLocalRun = 1u << 16;
/// The first phase of wide codes: one pass over the top this many high bits, then in cache.
inline constexpr int kTopDigitBits = 11;
/// Runs (and buckets) up to this long sort by insertion.
inline constexpr std::uint32_t kInsertionRun = 16;

/// Where phase 2 reads and writes: `high` holds the phase-1 items (index in the low word), in
/// order of their high bits; a run's result goes to the same positions of `out` and `order`.
struct RunSort {
  const std::uint64_t* high;
  const std::uint64_t* codes;
  std::uint64_t* out;
  std::uint32_t* order;
  std::uint64_t low_mask;

  [[nodiscard]] std::uint32_t index(std::uint32_t k) const { return static_cast<std::uint32_t>(high[k]); }
  /// Writes the code that phase 1 put at position b + j to position b + k.
  void emit(std::uint32_t b, std::uint32_t k, std::uint32_t j) const {
    const std::uint32_t i = index(b + j);
    out[b + k] = codes[i];
    order[b + k] = i;
  }

  /// Sorts a run of two: the most common length after phase 1 (a cell of the high bits with two
  /// primitives), where setting up local()'s items costs several times the comparison.
  void pair(std::uint32_t b) const {
    const std::uint32_t i0 = index(b), i1 = index(b + 1);
    const std::uint64_t c0 = codes[i0], c1 = codes[i1];
    const bool swap = (c1 & low_mask) < (c0 & low_mask);  // ties keep phase 1's order: stable
    out[b] = swap ? c1 : c0;
    order[b] = swap ? i1 : i0;
    out[b + 1] = swap ? c0 : c1;
    order[b + 1] = swap ? i0 : i1;
  }

  /// Sorts run [b, e) in cache; `items` and `spare` hold e - b entries each.
  void local(std::uint32_t b, std::uint32_t e, std::uint64_t* items, std::uint64_t* spare) const {
    const std::uint32_t m = e - b;
    // An item: the low code bits above, the position within the run below (a unique, stable
    // tie-break).
    std::uint64_t varying = 0;
    for (std::uint32_t j = 0; j < m; ++j) {
      items[j] = ((codes[index(b + j)] & low_mask) << 32) | j;
      varying |= (items[j] ^ items[0]) >> 32;
    }
    const std::uint64_t* sorted = items;
    if (varying != 0 && m <= kInsertionRun) {
      core::insertion_sort(items, m);
    } else if (varying != 0) {
      // One counting pass over the top varying bits (about one bucket per item), then each
      // bucket by insertion, or by std::sort where a skewed run piles many items into one
      // bucket. A comparison sort alone costs three times as much here: its branches mispredict.
      const int top = 63 - __builtin_clzll(varying);  // highest low-code bit that varies
      int k = 1;
      while (k < 11 && (1u << k) < m) ++k;
      if (k > top + 1) k = top + 1;
      const int shift = 32 + top + 1 - k;
      const std::uint32_t buckets = 1u << k;
      std::uint32_t start[(1u << 11) + 1];
      std::fill(start, start + buckets + 1, 0u);
      for (std::uint32_t j = 0; j < m; ++j) ++start[((items[j] >> shift) & (buckets - 1)) + 1];
      for (std::uint32_t d = 0; d < buckets; ++d) start[d + 1] += start[d];
      std::uint32_t cursor[1u << 11];
      std::copy(start, start + buckets, cursor);
      for (std::uint32_t j = 0; j < m; ++j) spare[cursor[(items[j] >> shift) & (buckets - 1)]++] = items[j];
      for (std::uint32_t d = 0; d < buckets; ++d) {
        const std::uint32_t size = start[d + 1] - start[d];
        if (size > kInsertionRun)
          std::sort(spare + start[d], spare + start[d + 1]);
        else if (size > 1)
          core::insertion_sort(spare + start[d], size);
      }
      sorted = spare;
    }
    for (std::uint32_t k = 0; k < m; ++k) emit(b, k, static_cast<std::uint32_t>(sorted[k]));
  }

  /// Sorts a long run [b, e) with the parallel radix sort.
  void parallel(std::uint32_t b, std::uint32_t e, int low_bits, MemoryCounter* mem) const {
    radix_sort_items(
        e - b, low_bits,
        [&](std::uint32_t j) { return ((codes[index(b + j)] & low_mask) << 32) | j; },
        [&](std::uint32_t k, std::uint64_t it) { emit(b, k, static_cast<std::uint32_t>(it)); }, mem);
  }
};

}  // namespace detail

/// Sorts `codes` stably by their bits below end_bit (the bits above are carried): `codes` then
/// holds the sorted codes (possibly in another buffer) and order[k] the index the k-th came from.
inline void sort_codes(Buffer<std::uint32_t>& codes, std::uint32_t* order, std::uint32_t n, int end_bit,
                       MemoryCounter* mem) {
  Buffer<std::uint32_t> out(n, mem);
  const std::uint32_t* in = codes.data();
  std::uint32_t* o = out.data();
  radix_sort_items(
      n, std::min(end_bit, 32), [in](std::uint32_t i) { return std::uint64_t{in[i]} << 32 | i; },
      [o, order](std::uint32_t k, std::uint64_t it) {
        o[k] = static_cast<std::uint32_t>(it >> 32);
        order[k] = static_cast<std::uint32_t>(it);
      },
      mem);
  codes.swap(out);
}

/// Phase 2 over the runs of equal high bits that start in [b, block_end) of the phase-1 items
/// (runs end by `limit`): each sorted by its low bits in this thread, or, when too long for
/// that, handed to `long_runs` for the parallel sort. `b` is known to start a run when
/// `run_starts_at_b`; else the items before it are read to find the first run that does.
template <class LongRuns>
void sort_runs(const detail::RunSort& run_sort, std::uint32_t b, std::uint32_t block_end, std::uint32_t limit,
               bool run_starts_at_b, int low_bits, LongRuns& long_runs) {
  const detail::RunSort rs = run_sort;  // a local copy: the output stores cannot alias it
  const std::uint64_t* h = rs.high;
  auto high_of = [h](std::uint32_t i) { return h[i] >> 32; };
  if (low_bits == 0) {  // nothing to sort runs by: every item stays where phase 1 put it
    for (; b < block_end; ++b) rs.emit(b, 0, 0);
    return;
  }
  std::vector<std::uint64_t> scratch;  // for runs too long for the stack (rare)
  if (!run_starts_at_b)
    while (b < block_end && b > 0 && high_of(b) == high_of(b - 1)) ++b;  // the first run that starts here
  while (b < block_end) {
    // A single item of its high bits (the common case): as it is.
    const std::uint64_t hb = high_of(b);
    std::uint32_t e = b + 1;
    if (e >= limit || high_of(e) != hb) {
      rs.emit(b, 0, 0);
      b = e;
      continue;
    }
    ++e;
    while (e < limit && high_of(e) == hb) ++e;
    const std::uint32_t m = e - b;
    if (m == 2) {
      rs.pair(b);
    } else if (m <= detail::kStackRun) {
      std::uint64_t items[detail::kStackRun], spare[detail::kStackRun];
      rs.local(b, e, items, spare);
    } else if (m <= detail::kLocalRun) {
      if (scratch.size() < 2 * std::size_t{m}) scratch.resize(2 * std::size_t{m});
      rs.local(b, e, scratch.data(), scratch.data() + m);
    } else {
      long_runs(b, e);
    }
    b = e;
  }
}

/// Phase 1 is a most-significant-digit pass over the top 11 high bits in use (one scatter
/// through memory instead of three LSD passes), then each bucket sorted by its other high bits
/// in cache, and its runs sorted at once while they are there. A bucket too long for the cache
/// is partitioned again by the next 11 bits, so skewed scenes (most items under a few top
/// digits) still end in cache; one whose high bits are all equal is one run for phase 2.
inline void sort_codes(Buffer<std::uint64_t>& codes, std::uint32_t* order, std::uint32_t n, int end_bit,
                       MemoryCounter* mem) {
  if (n == 0) return;
  end_bit = std::clamp(end_bit, 0, 64);
  const int low_bits = std::max(end_bit - 32, 0);
  const int high_bits = end_bit - low_bits;
  const std::uint64_t high_mask = high_bits >= 32 ? 0xffffffffull : (std::uint64_t{1} << high_bits) - 1;
  const std::uint64_t* in = codes.data();

  Buffer<std::uint64_t> high(n, mem);  // the phase-1 items, (high bits in use, index)
  std::uint64_t* h = high.data();
  Buffer<std::uint64_t> out(n, mem);
  const detail::RunSort run_sort{h, in, out.data(), order, (std::uint64_t{1} << low_bits) - 1};
  struct Bucket {
    std::uint32_t begin, end;
    int shift;  // the items share every key bit at and above this bit of the item
  };
  std::vector<Bucket> long_buckets;
  std::vector<std::pair<std::uint32_t, std::uint32_t>> long_runs;
  std::mutex long_mutex;
  auto add_long_run = [&](std::uint32_t b, std::uint32_t e) {
    const std::lock_guard<std::mutex> lock(long_mutex);
    long_runs.emplace_back(b, e);
  };
  // The buckets of one partition, from position `base`: in cache, or queued when long.
  auto sort_buckets = [&](const std::vector<std::uint32_t>& start, std::uint32_t base, int shift) {
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, start.size() - 1), [&](const auto& r) {
      std::vector<std::uint64_t> scratch;
      for (std::size_t d = r.begin(); d != r.end(); ++d) {
        const std::uint32_t b = base + start[d], e = base + start[d + 1], m = e - b;
        if (m == 0) continue;
        if (m > detail::kLocalRun) {
          const std::lock_guard<std::mutex> lock(long_mutex);
          long_buckets.push_back({b, e, shift});
          continue;
        }
        std::uint64_t spare[detail::kStackRun];
        if (m > detail::kStackRun && scratch.size() < m) scratch.resize(m);
        // Phase 2 reads the bucket where its sort left it (in h, or in the spare buffer),
        // through a view whose positions start at the bucket's. Its runs are at most m long,
        // so none is long (m <= kLocalRun).
        const std::uint64_t* sorted = sort_items_in_cache(h + b, m > detail::kStackRun ? scratch.data() : spare, m);
        const detail::RunSort bucket{sorted, in, run_sort.out + b, run_sort.order + b, run_sort.low_mask};
        sort_runs(bucket, 0, m, m, true, low_bits, add_long_run);  // neighbours' buckets are being sorted
      }
    });
  };

  const int top_bits = std::min(high_bits, detail::kTopDigitBits);
  const int top_shift = 32 + high_bits - top_bits;
  // The count reads the top digit straight from the code: its top_bits bits just below end_bit.
  sort_buckets(partition_items(
                   n, top_shift, top_bits,
                   [=](std::uint32_t i) { return ((in[i] >> low_bits) & high_mask) << 32 | i; }, h,
                   [=](std::uint32_t i) { return in[i]; }, end_bit - top_bits),
               0, top_shift);
  Buffer<std::uint64_t> spare;  // for partitions of long buckets
  while (!long_buckets.empty()) {
    const Bucket bk = long_buckets.back();
    long_buckets.pop_back();
    if (bk.shift <= 32) {  // every high bit equal: one run
      tbb::parallel_for(tbb::blocked_range<std::uint32_t>(bk.begin, bk.end, 1u << 14), [&](const auto& r) {
        sort_runs(run_sort, r.begin(), r.end(), bk.end, r.begin() == bk.begin, low_bits, add_long_run);
      });
      continue;
    }
    if (spare.size() == 0) spare = Buffer<std::uint64_t>(n, mem);
    const int shift = std::max(32, bk.shift - detail::kTopDigitBits);
    const std::uint32_t m = bk.end - bk.begin;
    const std::vector<std::uint32_t> start = partition_items(
        m, shift, bk.shift - shift, [h, b = bk.begin](std::uint32_t j) { return h[b + j]; }, spare.data() + bk.begin);
    std::copy(spare.data() + bk.begin, spare.data() + bk.end, h + bk.begin);
    sort_buckets(start, bk.begin, shift);
  }
  for (const auto& [b, e] : long_runs) run_sort.parallel(b, e, low_bits, mem);
  high.reset();
  codes.swap(out);
}

}  // namespace hlbvh::cpu
