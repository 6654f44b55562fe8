// The CPU backend's primitives against plain serial versions on random input.
#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <cstdint>
#include <numeric>
#include <random>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include "backend/cpu/cpu_backend.hpp"

namespace hlbvh {
namespace {

/// The backend's sort_codes on a copy of `keys`: the sorted codes and the index each came from.
template <class Key>
void sort_with_backend(const std::vector<Key>& keys, int bits, std::vector<Key>& sorted, std::vector<std::uint32_t>& order) {
  cpu::Backend be;
  const auto n = static_cast<std::uint32_t>(keys.size());
  auto codes = be.alloc<Key>(n);
  auto ids = be.alloc<std::uint32_t>(n);
  std::copy(keys.begin(), keys.end(), codes.data());
  be.sort_codes(codes, ids, n, bits);
  sorted.assign(codes.data(), codes.data() + n);
  order.assign(ids.data(), ids.data() + n);
}

/// Sorts `keys` with the backend over `bits` and checks the result against std::stable_sort of
/// the indices by the bits in use (the bits above are carried): the same order, the same codes.
template <class Key>
void expect_stable_sort(const std::vector<Key>& keys, int bits, const std::string& what) {
  const Key used = bits >= static_cast<int>(8 * sizeof(Key)) ? ~Key{0} : (Key{1} << bits) - 1;
  const auto n = static_cast<std::uint32_t>(keys.size());
  std::vector<std::uint32_t> expected(n);
  std::iota(expected.begin(), expected.end(), 0u);
  std::stable_sort(expected.begin(), expected.end(), [&](auto a, auto b) { return (keys[a] & used) < (keys[b] & used); });
  std::vector<Key> sorted;
  std::vector<std::uint32_t> order;
  sort_with_backend(keys, bits, sorted, order);
  for (std::uint32_t i = 0; i < n; ++i) {
    ASSERT_EQ(order[i], expected[i]) << what << " at " << i;
    ASSERT_EQ(sorted[i], keys[expected[i]]) << what << " at " << i;
  }
}

// Keys have `random_bits` random low bits and the fixed `high` bits above; sorted over `bits`.
template <class Key>
void check_sort(std::uint32_t n, int bits, std::uint32_t seed, int random_bits = -1, Key high = 0) {
  std::mt19937_64 rng(seed);
  if (random_bits < 0) random_bits = bits;
  const Key mask = (Key{1} << random_bits) - 1;
  const Key constant_mask = high;
  std::vector<Key> keys(n);
  for (auto& k : keys) k = (static_cast<Key>(rng()) & mask) | constant_mask;
  // Many duplicates too: stability is visible only with equal keys.
  for (std::uint32_t i = 0; i < n / 4; ++i) keys[rng() % n] = keys[rng() % n];
  expect_stable_sort(keys, bits, "n=" + std::to_string(n) + " bits=" + std::to_string(bits));
}

// The in-cache sort of the wide sort's phase-1 buckets scatters the two halves of its items
// from separate offsets: odd and even sizes, runs of equal digits (neighbours that share a
// digit, as Morton order makes them), equal keys and keys that vary in a few bits only.
TEST(BackendSort, InCacheSortOfBothHalvesMatchesSort) {
  std::mt19937_64 rng(29);
  for (int trial = 0; trial < 400; ++trial) {
    const auto m = static_cast<std::uint32_t>(1 + rng() % (trial % 10 == 0 ? 5000 : 300));
    const int key_bits = 1 + static_cast<int>(rng() % 32);
    const std::uint64_t key_mask = key_bits == 32 ? 0xffffffffull : (1ull << key_bits) - 1;
    std::vector<std::uint64_t> items(m), spare(m);
    std::uint64_t key = rng() & key_mask;
    for (std::uint32_t j = 0; j < m; ++j) {
      if (rng() % 3 != 0) key = rng() & key_mask;  // else a neighbour with the same key
      items[j] = key << 32 | j;
    }
    std::vector<std::uint64_t> want = items;
    std::sort(want.begin(), want.end());
    const std::uint64_t* sorted = cpu::sort_items_in_cache(items.data(), spare.data(), m);
    ASSERT_TRUE(sorted == items.data() || sorted == spare.data());
    ASSERT_EQ(std::vector<std::uint64_t>(sorted, sorted + m), want)
        << "trial " << trial << " m " << m << " key bits " << key_bits;
  }
}

TEST(BackendSort, ThirtyBitKeysMatchStableSort) {
  for (std::uint32_t n : {0u, 1u, 2u, 3u, 100u, 4097u, 65536u, 300001u}) check_sort<std::uint32_t>(n, 30, n + 1);
}

// The passes over the input split each block of ~32K items into two halves counted and
// scattered in turn from counters of their own: sizes around the block and half boundaries
// (odd halves, a last block shorter than the others), neighbours that share a key.
TEST(BackendSort, BlockHalvesOfEverySizeMatchStableSort) {
  std::mt19937_64 rng(41);
  for (std::uint32_t n : {5u, 32767u, 32768u, 32769u, 65537u, 98305u}) {
    std::vector<std::uint32_t> keys(n);
    std::uint32_t key = 0;
    for (auto& k : keys) {
      if (rng() % 4 == 0) key = static_cast<std::uint32_t>(rng()) & 0x3fffffffu;
      k = key;
    }
    expect_stable_sort(keys, 30, "runs, n=" + std::to_string(n));
    std::vector<std::uint64_t> wide(n);
    std::uint64_t w = 0;
    for (auto& k : wide) {
      if (rng() % 4 == 0) w = rng() & ((1ull << 63) - 1);
      k = w;
    }
    expect_stable_sort(wide, 63, "wide runs, n=" + std::to_string(n));
  }
}

TEST(BackendSort, SixtyThreeBitKeysMatchStableSort) {
  for (std::uint32_t n : {2u, 1000u, 200003u}) check_sort<std::uint64_t>(n, 63, n + 7);
}

// Wide keys sort in two phases (high 32 bits in use, then runs of equal high bits by the low
// bits); runs of every length class: single, pairs, insertion-sorted, in-cache radix, parallel.
TEST(BackendSort, WideKeysWithLongRunsOfEqualHighBitsMatchStableSort) {
  for (std::uint64_t cells : {1ull, 7ull, 60ull, 3000ull, 20000ull, 150000ull}) {
    std::mt19937_64 rng(cells);
    const std::uint32_t n = 200003;
    std::vector<std::uint64_t> keys(n);
    for (auto& k : keys) {
      const std::uint64_t low = rng() & ((1ull << 31) - 1);
      k = ((rng() % cells) << 31) | (rng() % 4 == 0 ? low & 0xff00u : low);
    }
    for (std::uint32_t i = 0; i < n / 4; ++i) keys[rng() % n] = keys[rng() % n];
    keys[n / 2] |= 1ull << 63;  // above the bits in use: carried, not sorted on
    expect_stable_sort(keys, 63, "cells=" + std::to_string(cells));
  }
}

// 64-bit keys with at most 32 bits in use have no low bits for phase 2: a run of equal keys too
// long for one thread (sorted in parallel blocks, one starting inside the run) must still come
// out whole and in phase 1's order. The bits above the ones in use are carried.
TEST(BackendSort, WideKeysWithNoLowBitsKeepLongRunsWhole) {
  std::mt19937_64 rng(13);
  const std::uint32_t n = 300001;
  std::vector<std::uint64_t> keys(n);
  for (auto& k : keys) {
    const std::uint64_t carried = rng() << 40;
    k = carried | (rng() % 3 == 0 ? 0x1234abcdull : rng() & 0xffffffffull);  // ~100K equal keys
  }
  expect_stable_sort(keys, 32, "no low bits");
}

// Wide keys go through one pass over their top 11 bits in use, then buckets in cache; skewed
// keys make buckets too long for that (partitioned again by the next bits), one whose high bits
// are all equal (a single run, sorted by its low bits in parallel), and ordinary ones.
TEST(BackendSort, WideKeysWithSkewedTopDigitsMatchStableSort) {
  std::mt19937_64 rng(11);
  const std::uint32_t n = 400001;
  std::vector<std::uint64_t> keys(n);
  const std::uint64_t crowded_top = 0x5a3ull << 52, same_high = 0x2b4c6d8eull << 31;
  for (auto& k : keys) {
    const std::uint64_t r = rng() & ((1ull << 63) - 1), kind = rng() % 10;
    if (kind < 5) {
      k = crowded_top | (r & ((1ull << 52) - 1));  // 200K under one top digit
    } else if (kind < 7) {
      k = same_high | (r & ((1ull << 31) - 1));  // 80K with equal high bits
    } else {
      k = r;
    }
  }
  for (std::uint32_t i = 0; i < n / 4; ++i) keys[rng() % n] = keys[rng() % n];
  expect_stable_sort(keys, 63, "skewed");
}

TEST(BackendSort, SkipsConstantDigitsAndStillSorts) {
  // Only the low 5 bits vary: every higher pass is skipped; and the reverse case.
  check_sort<std::uint32_t>(100000, 5, 3);
  check_sort<std::uint32_t>(100000, 30, 4, 12, 0x2ac00000u);
  check_sort<std::uint64_t>(100000, 63, 5, 40, 0x7ff0000000000000ull);
  const std::vector<std::uint32_t> keys(70000, 0x2aaaaaaau);
  std::vector<std::uint32_t> sorted, vals;
  sort_with_backend(keys, 30, sorted, vals);
  for (std::uint32_t i = 0; i < 70000; ++i) ASSERT_EQ(vals[i], i);
  EXPECT_EQ(sorted, keys);
}

// Bits at and above end_bit ride along unsorted, for 32- and 64-bit codes, and a 64-bit code
// whose bits in use fit in 32 (one phase) or reach a little past them (short low bits).
template <class Key>
void check_carried_bits(int bits, std::uint32_t seed) {
  std::mt19937_64 rng(seed);
  const std::uint32_t n = 150001;
  std::vector<Key> keys(n);
  for (auto& k : keys) k = static_cast<Key>(rng());
  for (std::uint32_t i = 0; i < n / 4; ++i) keys[rng() % n] = keys[rng() % n];
  expect_stable_sort(keys, bits, "bits=" + std::to_string(bits));
}

TEST(BackendSort, CarriesTheBitsAboveTheOnesInUse) {
  check_carried_bits<std::uint32_t>(20, 1);
  check_carried_bits<std::uint64_t>(20, 2);
  check_carried_bits<std::uint64_t>(32, 3);
  check_carried_bits<std::uint64_t>(40, 4);
  check_carried_bits<std::uint64_t>(63, 5);
}

TEST(BackendScan, ExclusiveScanMatchesSerial) {
  cpu::Backend be;
  std::mt19937 rng(5);
  for (std::uint32_t n : {0u, 1u, 17u, 16384u, 16385u, 1000000u}) {
    std::vector<std::uint32_t> in(n), out(n);
    for (auto& v : in) v = rng() % 7;
    const std::uint32_t total = be.exclusive_scan(in.data(), out.data(), n);
    std::uint32_t s = 0;
    for (std::uint32_t i = 0; i < n; ++i) {
      ASSERT_EQ(out[i], s) << "n=" << n << " i=" << i;
      s += in[i];
    }
    EXPECT_EQ(total, s);
  }
}

TEST(BackendFill, SetsExactlyTheItemsAskedFor) {
  cpu::Backend be;
  for (std::size_t n : {std::size_t{0}, std::size_t{1}, std::size_t{32767}, std::size_t{32768}, std::size_t{32769},
                        std::size_t{300001}}) {
    // A guard item on either side must keep its value.
    std::vector<std::uint8_t> bytes(n + 2, 7);
    be.fill(bytes.data() + 1, n, std::uint8_t{1});
    std::vector<std::uint32_t> words(n + 2, 7u);
    be.fill(words.data() + 1, n, 0xabcdu);
    EXPECT_EQ(bytes.front(), 7);
    EXPECT_EQ(bytes.back(), 7);
    EXPECT_EQ(words.front(), 7u);
    EXPECT_EQ(words.back(), 7u);
    EXPECT_EQ(std::count(bytes.begin() + 1, bytes.end() - 1, std::uint8_t{1}), static_cast<std::ptrdiff_t>(n)) << n;
    EXPECT_EQ(std::count(words.begin() + 1, words.end() - 1, 0xabcdu), static_cast<std::ptrdiff_t>(n)) << n;
  }
}

TEST(BackendSelect, SelectIndicesMatchesSerialCompaction) {
  cpu::Backend be;
  std::mt19937 rng(8);
  // Sizes around the compaction's blocks of 2^14 (one, two and many blocks), and densities from
  // none to all selected.
  for (std::uint32_t n : {0u, 1u, 1000u, 16384u, 32769u, 49153u, 300001u}) {
    for (std::uint32_t per_mille : {0u, 3u, 500u, 1000u}) {
      std::vector<std::uint8_t> flag(n);
      for (auto& f : flag) f = rng() % 1000 < per_mille ? 1 : 0;
      std::vector<std::uint32_t> expected;
      for (std::uint32_t i = 0; i < n; ++i)
        if (flag[i]) expected.push_back(i);
      std::vector<std::uint32_t> got(n + 1, 0xdeadbeefu);
      const std::uint8_t* fp = flag.data();
      const std::uint32_t count = be.select_indices(n, [=](std::uint32_t i) { return fp[i] != 0; }, got.data());
      ASSERT_EQ(count, expected.size()) << "n=" << n << " per mille " << per_mille;
      ASSERT_TRUE(std::equal(expected.begin(), expected.end(), got.begin())) << "n=" << n << " per mille " << per_mille;
      EXPECT_EQ(got[count], 0xdeadbeefu) << "wrote past the selected indices";
    }
  }
}

TEST(BackendSelect, SelectAndCountMatchesSerialCompactionAndCount) {
  cpu::Backend be;
  std::mt19937 rng(9);
  for (std::uint32_t n : {1u, 1000u, 16384u, 32769u, 49153u, 300001u}) {
    for (std::uint32_t per_mille : {0u, 3u, 500u, 1000u}) {
      std::vector<std::uint8_t> flag(n), mark(n);
      for (auto& f : flag) f = rng() % 1000 < per_mille ? 1 : 0;
      for (auto& m : mark) m = rng() % 3 == 0 ? 1 : 0;
      std::vector<std::uint32_t> expected;
      for (std::uint32_t i = 0; i < n; ++i)
        if (flag[i]) expected.push_back(i);
      const auto marked = static_cast<std::uint32_t>(std::count(mark.begin(), mark.end(), std::uint8_t{1}));
      const std::uint8_t* fp = flag.data();
      const std::uint8_t* mp = mark.data();
      cpu::Buffer<std::uint32_t> got;
      const auto r = be.select_and_count(
          n, [=](std::uint32_t i) { return fp[i] != 0; }, [=](std::uint32_t i) { return mp[i] != 0; }, got, 3u);
      ASSERT_EQ(r.selected, expected.size()) << "n=" << n << " per mille " << per_mille;
      EXPECT_EQ(r.counted, marked) << "n=" << n;
      ASSERT_EQ(got.size(), expected.size() + 3) << "room for the selected and the extra slots";
      EXPECT_TRUE(std::equal(expected.begin(), expected.end(), got.data())) << "n=" << n << " per mille " << per_mille;
    }
  }
}

TEST(BackendReduce, MinMaxAndSumMatchSerial) {
  cpu::Backend be;
  std::mt19937 rng(6);
  std::vector<std::uint32_t> v(500000);
  for (auto& x : v) x = rng();
  const std::uint32_t* p = v.data();
  const auto mx = be.reduce(static_cast<std::uint32_t>(v.size()), 0u, [=](std::uint32_t i) { return p[i]; },
                            [](std::uint32_t a, std::uint32_t b) { return std::max(a, b); });
  EXPECT_EQ(mx, *std::max_element(v.begin(), v.end()));
  const auto cnt = be.reduce(static_cast<std::uint32_t>(v.size()), 0u, [=](std::uint32_t i) { return p[i] & 1u; },
                             [](std::uint32_t a, std::uint32_t b) { return a + b; });
  EXPECT_EQ(cnt, std::count_if(v.begin(), v.end(), [](auto x) { return x & 1u; }));
}

TEST(BackendQueue, PushEmitsEveryItemExactlyOnce) {
  struct Item {
    std::uint32_t from, k;
  };
  for (int threads : {1, 2, 4}) {
    tbb::task_arena arena(threads);
    arena.execute([&] {
      cpu::Backend be;
      for (std::uint32_t n : {0u, 1u, 255u, 256u, 257u, 100000u}) {
        std::vector<Item> out(2 * n);
        const std::uint32_t count = be.push_queue<Item, 2>(
            n,
            [](std::uint32_t i) {
              core::Emit<Item, 2> e;
              for (std::uint32_t k = 0; k < i % 3 && k < 2; ++k) e.push(Item{i, k});
              return e;
            },
            out.data());
        std::uint32_t expected = 0;
        for (std::uint32_t i = 0; i < n; ++i) expected += std::min(i % 3, 2u);
        ASSERT_EQ(count, expected);
        std::vector<std::uint32_t> seen(n, 0);
        for (std::uint32_t j = 0; j < count; ++j) {
          ASSERT_LT(out[j].from, n);
          seen[out[j].from] |= 1u << out[j].k;
        }
        for (std::uint32_t i = 0; i < n; ++i) ASSERT_EQ(seen[i], (1u << std::min(i % 3, 2u)) - 1) << i;
      }
    });
  }
}

/// Blocks of random sizes, each taking a random part of its worst case (or all of it), built on
/// every thread: the arena's ranges lie inside its capacity and never overlap.
TEST(BackendBlockArena, RangesAreDisjointAndWithinCapacity) {
  for (int threads : {1, 2, 4}) {
    for (bool full : {false, true}) {
      tbb::task_arena arena(threads);
      arena.execute([&] {
        // Clusters of 1 to 64 primitives, a few of 300 to 5000 (regions of their own).
        std::mt19937 rng(static_cast<std::uint32_t>(threads * 2 + (full ? 1 : 0)));
        std::vector<std::uint32_t> sizes;
        std::uint32_t n = 0;
        while (n < 200000) {
          const std::uint32_t m = rng() % 50 == 0 ? 300 + rng() % 4700 : 1 + rng() % 64;
          sizes.push_back(m);
          n += m;
        }
        cpu::BlockArena blocks(n, static_cast<std::uint32_t>(threads));
        const std::size_t capacity = blocks.capacity();
        std::vector<std::pair<std::size_t, std::size_t>> ranges(sizes.size());
        tbb::parallel_for(std::size_t{0}, sizes.size(), [&](std::size_t i) {
          const std::uint32_t worst = 2 * sizes[i] - 1;
          const std::uint32_t used = full ? worst : 1 + static_cast<std::uint32_t>(i * 7919 % worst);
          const std::size_t end = blocks.reserve(worst);
          ranges[i] = {end - used, end};
          blocks.commit(end, worst, used);
        });
        std::sort(ranges.begin(), ranges.end());
        for (std::size_t i = 0; i < ranges.size(); ++i) {
          ASSERT_LE(ranges[i].second, capacity);
          if (i > 0) ASSERT_LE(ranges[i - 1].second, ranges[i].first) << "overlap at " << i;
        }
      });
    }
  }
}

// A thread keeps the cursor it first took from an arena; more threads than the arena was made
// for (here plain threads outside oneTBB, as a worker that came back in another slot would
// be) must still get disjoint ranges within the bound: the late ones take regions of their own.
TEST(BackendBlockArena, MoreThreadsThanCursorsStayDisjoint) {
  constexpr std::uint32_t kCursors = 2, kThreads = 6, kBlocksPerThread = 20000;
  const std::uint32_t n = kThreads * kBlocksPerThread * 8;
  cpu::BlockArena blocks(n, kCursors);
  const std::size_t capacity = blocks.capacity();
  std::vector<std::vector<std::pair<std::size_t, std::size_t>>> ranges(kThreads);
  std::vector<std::thread> pool;
  std::atomic<std::uint32_t> ready{0};
  for (std::uint32_t t = 0; t < kThreads; ++t) {
    pool.emplace_back([&, t] {
      ready.fetch_add(1);
      while (ready.load() < kThreads) std::this_thread::yield();  // all at once
      for (std::uint32_t i = 0; i < kBlocksPerThread; ++i) {
        const std::uint32_t worst = 2 * (1 + (t * 31 + i) % 8) - 1;  // clusters of 1 to 8
        const std::uint32_t used = 1 + (i * 7919 + t) % worst;
        const std::size_t end = blocks.reserve(worst);
        ranges[t].emplace_back(end - used, end);
        blocks.commit(end, worst, used);
      }
    });
  }
  for (auto& th : pool) th.join();
  std::vector<std::pair<std::size_t, std::size_t>> all;
  for (const auto& r : ranges) all.insert(all.end(), r.begin(), r.end());
  std::sort(all.begin(), all.end());
  for (std::size_t i = 0; i < all.size(); ++i) {
    ASSERT_LE(all[i].second, capacity);
    if (i > 0) ASSERT_LE(all[i - 1].second, all[i].first) << "overlap at " << i;
  }
}

}  // namespace
}  // namespace hlbvh
