// Where the CPU backend's bottom blocks are built (pipeline/bottom_block.hpp): one below the
// other, in chunks of scratch nodes that each thread takes for itself, so that they lie dense.
//
// A block is built downward from an end with its worst case, 2m - 1 nodes for m primitives,
// free below it, but takes about a third of that (leaves hold several primitives). Given a
// region of its own per task, as before, the scratch was two thirds holes, each block a few
// lines on lines of its own, and finalize's copy of the blocks read them at L3 latency, one
// block at a time (docs/PERFORMANCE.md, change 80). Here the next block starts where the last
// one ended; a block whose worst case would not fit a chunk's thirty-second part takes a region
// of its own.
#pragma once

#include <algorithm>
#include <atomic>
#include <cstddef>
#include <cstdint>
#include <stdexcept>
#include <vector>

namespace hlbvh::cpu {

/// Cache-line aligned, the fields every reserve reads on a line of their own, and the two
/// counters the threads write on the next: the arena lives on the stack of the stage, whose
/// neighbouring words (the parallel loop's task counts) the threads write all the time, and
/// sharing a line with them cost the robot's 2-thread build ~1% in these reads (perf: a third
/// of build_bottom_block's samples at 2 threads on two loads of the arena, none at 1 thread).
class alignas(64) BlockArena {
 public:
  /// For the blocks of n primitives, with `threads` threads building them.
  BlockArena(std::uint32_t n, std::uint32_t threads)
      : threads_(std::max(threads, 1u)),
        chunk_(std::clamp<std::size_t>(2 * std::size_t{n} / (8 * threads_), 4096, std::size_t{1} << 16)),
        small_(chunk_ / 32),
        capacity_(bound(n, threads_, chunk_)),
        cursors_(threads_) {}

  /// Scratch nodes the blocks of n primitives may need. Every chunk a thread leaves behind is
  /// full to within one small block's worst case (a thirty-second of it), so the small blocks
  /// need at most 32/31 of their worst cases, 2 nodes a primitive, plus each thread's chunk in
  /// use; a large block takes its worst case.
  [[nodiscard]] std::size_t capacity() const { return capacity_; }

  /// Where a block of at most `worst` nodes may end (its nodes go below), in this thread's chunk
  /// or, for a large block, in a region of its own.
  std::size_t reserve(std::uint32_t worst) {
    Cursor* c = cursor();
    if (worst > small_ || !c) return take(worst) + worst;
    if (c->end - c->lo < worst) {
      c->lo = take(chunk_);
      c->end = c->lo + chunk_;
    }
    return c->end;
  }

  /// The block that ends at `end` (from reserve(worst)) took `used` nodes.
  void commit(std::size_t end, std::uint32_t worst, std::uint32_t used) {
    Cursor* c = cursor();
    if (worst > small_ || !c) return;
    c->end = end - used;
  }

 private:
  struct alignas(64) Cursor {  // a line each: the threads write theirs all the time
    std::size_t lo = 0, end = 0;
  };

  static std::size_t bound(std::uint32_t n, std::size_t threads, std::size_t chunk) {
    const std::size_t worst = 2 * std::size_t{n};
    return worst + worst / 31 + 1 + (threads + 1) * chunk;
  }
  std::size_t take(std::size_t k) {
    const std::size_t at = next_.fetch_add(k, std::memory_order_relaxed);
    // Unreachable by the bound above; a clear error rather than a write past the scratch.
    if (at + k > capacity_) throw std::logic_error("hlbvh: bottom block scratch exhausted");
    return at;
  }
  /// This thread's cursor: the first `threads` claims each get a cursor of their own, kept
  /// thread-local (arenas told apart by a serial number, since a later one may lie at the same
  /// address); any further claim gets none, and its blocks take regions of their own, so that
  /// at most `threads` chunks are ever part used, as the bound above assumes. (A thread that
  /// works for two builds at once claims again each time it comes back: slower, still within
  /// the bound.) A cursor goes with a thread, not with its slot in oneTBB's arena: a worker may
  /// leave the arena between the stage's levels and come back in another slot. (Asking
  /// oneTBB for the slot at each reserve and commit cost ~1% of a build of small clusters.)
  Cursor* cursor() {
    struct Cached {
      std::uint64_t serial = 0;
      Cursor* cursor = nullptr;
    };
    thread_local Cached cached;
    if (cached.serial != serial_) {
      const std::size_t i = claimed_.fetch_add(1, std::memory_order_relaxed);
      cached = {serial_, i < threads_ ? &cursors_[i] : nullptr};
    }
    return cached.cursor;
  }
  static std::uint64_t next_serial() {
    static std::atomic<std::uint64_t> serial{0};
    return serial.fetch_add(1, std::memory_order_relaxed) + 1;
  }

  std::size_t threads_;
  std::size_t chunk_;
  std::size_t small_;
  std::size_t capacity_;
  std::vector<Cursor> cursors_;
  std::uint64_t serial_ = next_serial();
  alignas(64) std::atomic<std::size_t> next_{0};
  std::atomic<std::size_t> claimed_{0};  // cursors handed out
};

}  // namespace hlbvh::cpu
