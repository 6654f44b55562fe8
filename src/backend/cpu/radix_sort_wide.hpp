// Sorting wide keys (more than 32 bits in use) for the CPU backend, with the result of a full
// LSD radix sort at about the cost of sorting 32-bit keys.
//
// Phase 1 sorts (high 32 bits in use, position) pairs with the 32-bit radix sort and gathers the
// keys and values into that order. Phase 2 sorts every run of equal high bits by the remaining
// low bits. Morton codes make the runs short (a few primitives per cell of a 2^10-per-axis grid)
// except where a scene's detail is far finer than its extent; short runs sort in cache, long
// ones through the parallel sort. Both phases are stable, so the result equals one stable sort
// over all the bits in use: the same pairs, in the same order, as the device's radix sort.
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
/// Runs (and buckets) up to this long sort by insertion.
inline constexpr std::uint32_t kInsertionRun = 16;

/// Writes run [b, e) of (src_keys, src_vals), ordered stably by the key bits below `low_bits`
/// (at most 32), to the same positions of (dst_keys, dst_vals). `items` and `spare` hold e - b
/// entries each.
inline void sort_local_run(const std::uint64_t* src_keys, const std::uint32_t* src_vals, std::uint64_t* dst_keys,
                           std::uint32_t* dst_vals, std::uint32_t b, std::uint32_t e, int low_bits,
                           std::uint64_t* items, std::uint64_t* spare) {
  const std::uint32_t m = e - b;
  const std::uint64_t low_mask = low_bits >= 32 ? 0xffffffffull : (std::uint64_t{1} << low_bits) - 1;
  // An item: the low key bits above, the index within the run below (a unique, stable tie-break).
  std::uint64_t varying = 0;
  for (std::uint32_t i = 0; i < m; ++i) {
    items[i] = ((src_keys[b + i] & low_mask) << 32) | i;
    varying |= (items[i] ^ items[0]) >> 32;
  }
  const std::uint64_t* sorted = items;
  if (varying != 0 && m <= kInsertionRun) {
    core::insertion_sort(items, m);
  } else if (varying != 0) {
    // One counting pass over the top varying bits (about one bucket per item), then each bucket
    // by insertion, or by std::sort where a skewed run piles many items into one bucket. A
    // comparison sort alone costs three times as much here: its branches mispredict.
    const int top = 63 - __builtin_clzll(varying);  // highest low-key bit that varies
    int k = 1;
    while (k < 11 && (1u << k) < m) ++k;
    if (k > top + 1) k = top + 1;
    const int shift = 32 + top + 1 - k;
    const std::uint32_t buckets = 1u << k;
    std::uint32_t start[(1u << 11) + 1];
    std::fill(start, start + buckets + 1, 0u);
    for (std::uint32_t i = 0; i < m; ++i) ++start[((items[i] >> shift) & (buckets - 1)) + 1];
    for (std::uint32_t d = 0; d < buckets; ++d) start[d + 1] += start[d];
    std::uint32_t cursor[1u << 11];
    std::copy(start, start + buckets, cursor);
    for (std::uint32_t i = 0; i < m; ++i) spare[cursor[(items[i] >> shift) & (buckets - 1)]++] = items[i];
    for (std::uint32_t d = 0; d < buckets; ++d) {
      const std::uint32_t size = start[d + 1] - start[d];
      if (size > kInsertionRun)
        std::sort(spare + start[d], spare + start[d + 1]);
      else if (size > 1)
        core::insertion_sort(spare + start[d], size);
    }
    sorted = spare;
  }
  for (std::uint32_t i = 0; i < m; ++i) {
    const std::uint32_t k = static_cast<std::uint32_t>(sorted[i]);
    dst_keys[b + i] = src_keys[b + k];
    dst_vals[b + i] = src_vals[b + k];
  }
}

}  // namespace detail

/// Sorts (keys, vals) stably by the key bits below `end_bit`, for 32 < end_bit <= 64.
inline void radix_sort_pairs_wide(std::uint64_t* keys, std::uint32_t* vals, std::uint32_t n, int end_bit,
                                  MemoryCounter* mem) {
  if (n < 2) return;
  const int low_bits = end_bit - 32;
  const std::uint32_t grain = 1u << 14;

  // Phase 1: the order of the high 32 bits in use, and everything gathered into it.
  Buffer<std::uint64_t> sorted_keys(n, mem);
  Buffer<std::uint32_t> sorted_vals(n, mem);
  Buffer<std::uint32_t> high(n, mem);
  {
    Buffer<std::uint32_t> pos(n, mem);
    std::uint32_t* h = high.data();
    std::uint32_t* p = pos.data();
    tbb::parallel_for(tbb::blocked_range<std::uint32_t>(0, n, grain), [&](const auto& r) {
      for (std::uint32_t i = r.begin(); i != r.end(); ++i) {
        h[i] = static_cast<std::uint32_t>(keys[i] >> low_bits);
        p[i] = i;
      }
    });
    radix_sort_pairs<std::uint32_t>(h, p, n, 32, mem);
    tbb::parallel_for(tbb::blocked_range<std::uint32_t>(0, n, grain), [&](const auto& r) {
      for (std::uint32_t i = r.begin(); i != r.end(); ++i) {
        sorted_keys.data()[i] = keys[p[i]];
        sorted_vals.data()[i] = vals[p[i]];
      }
    });
  }

  // Phase 2: each run of equal high bits, by its low bits, back into (keys, vals). A block of
  // positions owns the runs that start in it; runs too long to sort locally are copied and
  // sorted afterwards by the parallel sort.
  const std::uint32_t* h = high.data();
  std::vector<std::pair<std::uint32_t, std::uint32_t>> long_runs;
  std::mutex long_runs_mutex;
  tbb::parallel_for(tbb::blocked_range<std::uint32_t>(0, n, grain), [&](const auto& r) {
    std::vector<std::uint64_t> scratch;  // for runs too long for the stack (rare)
    std::uint32_t b = r.begin();
    while (b < r.end() && b > 0 && h[b] == h[b - 1]) ++b;  // the first run that starts here
    while (b < r.end()) {
      std::uint32_t e = b + 1;
      while (e < n && h[e] == h[b]) ++e;
      if (e - b == 1) {
        keys[b] = sorted_keys.data()[b];
        vals[b] = sorted_vals.data()[b];
      } else if (e - b <= detail::kStackRun) {
        std::uint64_t items[detail::kStackRun], spare[detail::kStackRun];
        detail::sort_local_run(sorted_keys.data(), sorted_vals.data(), keys, vals, b, e, low_bits, items, spare);
      } else if (e - b <= detail::kLocalRun) {
        if (scratch.size() < 2 * std::size_t{e - b}) scratch.resize(2 * std::size_t{e - b});
        detail::sort_local_run(sorted_keys.data(), sorted_vals.data(), keys, vals, b, e, low_bits, scratch.data(),
                               scratch.data() + (e - b));
      } else {
        std::copy(sorted_keys.data() + b, sorted_keys.data() + e, keys + b);
        std::copy(sorted_vals.data() + b, sorted_vals.data() + e, vals + b);
        const std::lock_guard<std::mutex> lock(long_runs_mutex);
        long_runs.emplace_back(b, e);
      }
      b = e;
    }
  });
  sorted_keys.reset();
  sorted_vals.reset();
  high.reset();
  for (const auto& [b, e] : long_runs) radix_sort_pairs<std::uint64_t>(keys + b, vals + b, e - b, low_bits, mem);
}

}  // namespace hlbvh::cpu
