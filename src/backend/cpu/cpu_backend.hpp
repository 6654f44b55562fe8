// The CPU backend: the few parallel primitives the pipeline stages are written against, on oneTBB.
#pragma once

#include <algorithm>
#include <atomic>
#include <cstdint>
#include <cstring>
#include <vector>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_reduce.h>
#include <tbb/parallel_scan.h>
#include <tbb/partitioner.h>
#include <tbb/task_group.h>
#include <tbb/task_arena.h>

#include "backend/cpu/block_arena.hpp"
#include "backend/cpu/memory.hpp"
#include "backend/cpu/sort_codes.hpp"
#include "core/emit.hpp"
#include "core/sweep_box.hpp"

namespace hlbvh::cpu {

class Backend {
 public:
  template <class T>
  using Buffer = cpu::Buffer<T>;
  /// Box arithmetic of the stages' host loops: SSE where the compiler has it.
  using Sweep = core::DefaultSweep;

  /// Clusters per work item when the level passes bin large tasks (local bins, then one merge):
  /// for the backends derived from this one that make the top level by level passes (tests).
  static constexpr std::uint32_t kTopChunk = 256;
  /// Primitives per map call of the prepare pass (a loop whose bounds stay in registers), and
  /// such calls per parallel task.
  static constexpr std::uint32_t kPrepareChunk = 64;
  static constexpr std::uint32_t kPrepareGrain = 64;
  static constexpr const char* kName = "cpu";
  /// Bottom tasks of at most bottom_block_size() primitives are built depth-first by one thread
  /// into output-format blocks (pipeline/bottom_block.hpp): a block's primitives stay in cache.
  /// Large blocks save level passes; enough of them per thread keep the threads balanced.
  static constexpr std::uint32_t kBottomBlock = 1u << 16;
  /// Where the blocks are built, dense (backend/cpu/block_arena.hpp).
  using BlockArena = cpu::BlockArena;
  [[nodiscard]] std::uint32_t bottom_block_size(std::uint32_t primitives) const {
    return std::clamp<std::uint32_t>(primitives / (8 * threads()), 4096, kBottomBlock);
  }
  /// Top-level tasks of at most top_block_size() clusters are built depth-first by one thread
  /// (pipeline/top_block.hpp); the level passes are only for the widest levels above them.
  /// About eight such tasks a thread: with four, the thread left alone with the last one had
  /// idled its partner for half a task (oneTBB's idle loop 4.8% of the robot's samples at 2
  /// threads, 4.0% with eight; docs/PERFORMANCE.md, change 101). The tree does not depend on it.
  static constexpr std::uint32_t kTopBlockMax = 4096;
  [[nodiscard]] std::uint32_t top_block_size(std::uint32_t clusters) const {
    return std::clamp<std::uint32_t>(clusters / (8 * threads()), 64, kTopBlockMax);
  }
  /// Clusters per parallel item where a top task is split by all threads (pipeline/top_tree.hpp).
  static constexpr std::uint32_t kTopWideChunk = 1024;

  /// The threads the builds may use (the arena's).
  [[nodiscard]] static std::uint32_t threads() {
    return static_cast<std::uint32_t>(tbb::this_task_arena::max_concurrency());
  }
  /// Tasks run in parallel with their caller until it waits for them (run, wait, cancel).
  using TaskGroup = tbb::task_group;

  template <class T>
  [[nodiscard]] Buffer<T> alloc(std::size_t n) {
    return Buffer<T>(n, &memory_);
  }

  // Local copies of the stage's lambda: each parallel task calls one held in a local. Reached
  // through the reference the task captures, the lambda's members (the stage's pointers and
  // sizes) may alias whatever the lambda stores, so the compiler reloads them for every item; a
  // local copy whose address does not escape stays in registers.

  /// Light items per parallel task when the caller gives no grain.
  static constexpr std::uint32_t kDefaultGrain = 256;

  /// Runs f(i) for i in [0, n). `grain` is how many items make one parallel task: the default
  /// suits light items; stages whose items are heavy (a whole subtree each) pass 1. Ranges of at
  /// most two tasks run inline: the deep levels of a build are tiny.
  template <class F>
  void for_each(std::uint32_t n, F f, std::uint32_t grain = kDefaultGrain) {
    if (grain == 0) grain = kDefaultGrain;
    if (n <= 2 * grain) {
      for (std::uint32_t i = 0; i < n; ++i) f(i);
      return;
    }
    tbb::parallel_for(tbb::blocked_range<std::uint32_t>(0, n, grain), [&](const auto& r) {
      F local = f;  // a local copy: see above
      for (std::uint32_t i = r.begin(); i != r.end(); ++i) local(i);
    });
  }

  /// Reduction of map(i) with an associative, commutative op whose result is order-independent
  /// (min, max, integer sums): the same on any thread count. map(i) runs exactly once per i, so
  /// it may also write (a stage can fuse a pass into its reduction). `grain`: items per parallel
  /// task, 0 for the default (light items).
  template <class T, class Map, class Op>
  [[nodiscard]] T reduce(std::uint32_t n, T identity, Map map, Op op, std::uint32_t grain = 0) {
    return tbb::parallel_reduce(
        tbb::blocked_range<std::uint32_t>(0, n, grain == 0 ? 4096 : grain), identity,
        [&](const auto& r, T acc) {
          Map local = map;  // a local copy: see above
          for (std::uint32_t i = r.begin(); i != r.end(); ++i) acc = op(acc, local(i));
          return acc;
        },
        op);
  }

  /// out[i] = sum of in[0..i); returns the total. `in` and `out` must not overlap.
  std::uint32_t exclusive_scan(const std::uint32_t* in, std::uint32_t* out, std::uint32_t n) {
    if (n <= 16384) {
      std::uint32_t s = 0;
      for (std::uint32_t i = 0; i < n; ++i) {
        out[i] = s;
        s += in[i];
      }
      return s;
    }
    return tbb::parallel_scan(
        tbb::blocked_range<std::uint32_t>(0, n, 8192), 0u,
        [&](const auto& r, std::uint32_t sum, bool final) {
          for (std::uint32_t i = r.begin(); i != r.end(); ++i) {
            if (final) out[i] = sum;
            sum += in[i];
          }
          return sum;
        },
        [](std::uint32_t a, std::uint32_t b) { return a + b; });
  }

  /// Stream compaction of indices: writes every i in [0, n) with pred(i), in increasing order,
  /// to out and returns how many there are (out has room for them all). select_and_count's
  /// one pass with nothing counted.
  template <class Pred>
  std::uint32_t select_indices(std::uint32_t n, Pred pred, std::uint32_t* out) {
    return select_into(n, pred, [](std::uint32_t) { return false; }, [out](std::uint32_t) { return out; })
        .selected;
  }

  /// What select_and_count found: how many indices it selected and how many it counted.
  struct SelectCount {
    std::uint32_t selected;
    std::uint32_t counted;
  };
  /// select_indices and a count of count_if(i) over [0, n) in one pass over the input: `out`
  /// becomes a buffer of the selected indices, in increasing order, and `extra` slots more (the
  /// caller's to write). The clusters stage's heads and statistic in one read of the codes
  /// instead of the three of a reduction and a compaction.
  template <class Pred, class Count>
  SelectCount select_and_count(std::uint32_t n, Pred pred, Count count_if, Buffer<std::uint32_t>& out,
                               std::uint32_t extra) {
    return select_into(n, pred, count_if, [&](std::uint32_t selected) {
      out = alloc<std::uint32_t>(std::size_t{selected} + extra);
      return out.data();
    });
  }

  /// Sorts `codes` stably by their bits below end_bit: `codes` then holds the sorted codes (it
  /// may have been swapped for another buffer) and order[k] the index the k-th code came from.
  template <class Key>
  void sort_codes(Buffer<Key>& codes, Buffer<std::uint32_t>& order, std::uint32_t n, int end_bit) {
    cpu::sort_codes(codes, order.data(), n, end_bit, &memory_);
  }

  /// The work-queue push: f(i) returns what task i emits; the emitted tasks are appended to
  /// `out`. Each chunk of tasks gathers its output locally (the thread-local prefix) and takes
  /// its place in the queue with one atomic, the CPU form of the seed's per-warp atomic.
  /// The order of the queue depends on timing; nothing downstream depends on that order.
  template <class Task, int K, class F>
  std::uint32_t push_queue(std::uint32_t n, F f, Task* out, std::uint32_t grain = kQueueChunk) {
    grain = std::clamp<std::uint32_t>(grain, 1, kQueueChunk);
    std::atomic<std::uint32_t> tail{0};
    auto run = [&](std::uint32_t b, std::uint32_t e) {
      Task local[K * kQueueChunk];
      F emit = f;  // a local copy: see above
      std::uint32_t c = 0;
      for (std::uint32_t i = b; i < e; ++i) {
        const core::Emit<Task, K> em = emit(i);
        for (std::uint32_t j = 0; j < em.count; ++j) local[c++] = em.items[j];
      }
      if (c == 0) return;  // nothing to copy: `out` may be an empty queue's null, which memcpy must not get
      const std::uint32_t base = tail.fetch_add(c, std::memory_order_relaxed);
      std::memcpy(static_cast<void*>(out + base), local, c * sizeof(Task));
    };
    if (n <= grain) {
      run(0, n);
    } else {
      tbb::parallel_for(
          tbb::blocked_range<std::uint32_t>(0, n, grain),
          [&](const auto& r) { run(r.begin(), r.end()); }, tbb::simple_partitioner());
    }
    return tail.load();
  }

  template <class T>
  [[nodiscard]] T read(const T* p) {
    return *p;
  }
  template <class T>
  void write(T* p, const T& v) {
    *p = v;
  }
  /// Sets n items to v: std::fill_n over chunks (a memset for bytes), a chunk per task.
  template <class T>
  void fill(T* p, std::size_t n, const T& v) {
    constexpr std::size_t kChunk = 1u << 15;
    const auto chunks = static_cast<std::uint32_t>((n + kChunk - 1) / kChunk);
    for_each(chunks, [=](std::uint32_t c) {
      const std::size_t b = c * kChunk;
      std::fill_n(p + b, std::min(kChunk, n - b), v);
    }, 1);
  }
  /// Copies device data to the host; on the CPU a plain copy.
  template <class T>
  void download(T* host_dst, const T* src, std::size_t n) {
    if (n) std::memcpy(static_cast<void*>(host_dst), src, n * sizeof(T));
  }
  void synchronize() {}

  [[nodiscard]] std::size_t peak_bytes() const { return memory_.peak; }
  MemoryCounter& memory() { return memory_; }

 private:
  /// The compaction behind select_indices and select_and_count: each fixed block of kSelectBlock
  /// indices gathers its selected ones at its own place in a scratch array, in one pass that
  /// also counts count_if, and the selected (the few) then move to their places in
  /// dest(total), a pointer with room for them. Without a branch on pred, which mispredicts
  /// where it holds every few items (cluster heads of small clusters): every index is written
  /// at the block's next place and kept only when selected; that place never passes the
  /// index's own, so the writes stay in the block's part of the scratch.
  static constexpr std::uint32_t kSelectBlock = 1u << 14;
  template <class Pred, class Count, class Dest>
  SelectCount select_into(std::uint32_t n, Pred pred, Count count_if, Dest dest) {
    const std::uint32_t blocks = (n + kSelectBlock - 1) / kSelectBlock;
    Buffer<std::uint32_t> scratch(n, &memory_);
    std::vector<std::uint32_t> selected(blocks + 1, 0u), counted(blocks, 0u);
    auto gather = [&](std::uint32_t blk) {
      Pred p = pred;  // local copies: see above
      Count c = count_if;
      std::uint32_t* to = scratch.data() + std::size_t{blk} * kSelectBlock;
      std::uint32_t at = 0, k = 0;
      const std::uint32_t b = blk * kSelectBlock, e = std::min(n, b + kSelectBlock);
      for (std::uint32_t i = b; i < e; ++i) {
        to[at] = i;
        at += p(i) ? 1u : 0u;
        k += c(i) ? 1u : 0u;
      }
      selected[blk + 1] = at;
      counted[blk] = k;
    };
    if (blocks <= 2) {
      for (std::uint32_t blk = 0; blk < blocks; ++blk) gather(blk);
    } else {
      tbb::parallel_for(std::uint32_t{0}, blocks, gather);
    }
    std::uint32_t total_counted = 0;
    for (std::uint32_t blk = 0; blk < blocks; ++blk) {
      selected[blk + 1] += selected[blk];
      total_counted += counted[blk];
    }
    std::uint32_t* o = dest(selected[blocks]);
    for_each(blocks, [&](std::uint32_t blk) {
      const std::uint32_t m = selected[blk + 1] - selected[blk];
      if (m) std::memcpy(o + selected[blk], scratch.data() + std::size_t{blk} * kSelectBlock, m * sizeof(std::uint32_t));
    }, 1);
    return {selected[blocks], total_counted};
  }

  static constexpr std::uint32_t kQueueChunk = 256;
  MemoryCounter memory_;
};

}  // namespace hlbvh::cpu
