// Bandwidth floor of our build: bytes the stages must move, divided by a measured memcpy rate.
#include "bandwidth.hpp"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <new>

#include "timing.hpp"

namespace hlbvh::bench {

namespace {

struct FreeDeleter {
  void operator()(void* p) const { std::free(p); }
};

}  // namespace

double measure_copy_bandwidth(std::size_t bytes) {
  constexpr std::size_t kBlock = std::size_t{1} << 22;  // 4 MiB per task
  bytes = (bytes + kBlock - 1) / kBlock * kBlock;
  std::unique_ptr<char, FreeDeleter> src(static_cast<char*>(std::aligned_alloc(64, bytes)));
  std::unique_ptr<char, FreeDeleter> dst(static_cast<char*>(std::aligned_alloc(64, bytes)));
  if (!src || !dst) throw std::bad_alloc();
  const std::size_t blocks = bytes / kBlock;
  // First touch in parallel too, so pages are not faulted in inside the clock.
  tbb::parallel_for(std::size_t{0}, blocks, [&](std::size_t b) {
    std::memset(src.get() + b * kBlock, static_cast<int>(b & 0x7f), kBlock);
    std::memset(dst.get() + b * kBlock, 0, kBlock);
  });
  auto copy = [&] {
    const auto t0 = Clock::now();
    tbb::parallel_for(std::size_t{0}, blocks,
                      [&](std::size_t b) { std::memcpy(dst.get() + b * kBlock, src.get() + b * kBlock, kBlock); });
    return ms_since(t0);
  };
  copy();  // warm-up
  double best = 1e300;
  for (int i = 0; i < 10; ++i) best = std::min(best, copy());
  return 2.0 * static_cast<double>(bytes) / (best / 1000.0);  // read + write
}

// A lower bound in spirit: each array a stage must stream is counted once per pass that streams
// it, at its size in the pipeline (src/pipeline/*.hpp, src/backend/cpu/radix_sort.hpp). Caches,
// write-allocate traffic, random-access overfetch (whole cache lines for 4-byte reads), the
// binary searches and work queues of emit_bottom and the scans' second passes are NOT counted,
// so a build whose data must cross DRAM cannot beat it; for meshes whose arrays fit in the
// last-level cache it is not a real floor (the bytes need not reach DRAM at all).
ByteModel pipeline_bytes(std::size_t triangles, std::size_t vertices, std::size_t clusters,
                         std::size_t output_nodes, int morton_bits) {
  const double n = static_cast<double>(triangles);
  const double v = static_cast<double>(vertices);
  const double c = static_cast<double>(clusters);
  const double key = morton_bits > 32 ? 8.0 : 4.0;      // bytes of one Morton code
  const int passes = (morton_bits + 10) / 11;           // 30-bit codes: LSD passes of <= 11 bits
  const double inner = n > 0 ? n - 1 : 0;               // bottom inner nodes before collapsing
  ByteModel m;
  auto term = [&](const char* stage, double bytes) {
    m.terms.emplace_back(stage, bytes);
    m.total += bytes;
  };
  // prepare: one pass reads 12 B of indices per triangle and 12 B per vertex (at least once)
  // and writes the 24 B box, reducing the bounds on the way. (The validity flags and the
  // compaction exist only when a triangle is excluded and are not counted.)
  term("prepare", n * (12 + 24) + v * 12);
  // morton: read the 24 B box, write the code and the 4 B identity index.
  term("morton", n * (24 + key + 4));
  // sort, as the CPU backend does it (backend/cpu/sort_codes.hpp): 63-bit codes in two phases,
  // the items pass (read the code, write an 8 B (high bits, index) item, counting the top digit
  // on the way), one most-significant-digit scatter (read and write the item), then each bucket
  // sorted in cache with its runs, whose low bits are read through the indices (8 B) and written
  // out with the index (8 + 4 B); 30-bit codes by LSD passes over 8 B items (the items pass, a
  // scatter per pass, a count for each pass after the first). Then the gather of boxes into
  // sorted order (4 B index, 24 B box read, 24 B box written).
  const double sort_bytes = morton_bits > 32 ? n * (8 + 8 + 16 + 8 + 12)
                                             : n * (4 + 8) + passes * n * 16 + (passes - 1) * n * 8;
  term("sort", sort_bytes + n * (4 + 24 + 24));
  // clusters, as the CPU does it: one reduction over the codes (heads and the collision
  // statistic), then the compaction's counting and writing passes over the codes (no flag or
  // rank arrays), each cluster's first slot written.
  term("clusters", n * (3 * key) + c * 4);
  // emit_bottom + bounds_bottom, one term because small subtrees are finished (boxes included)
  // inside emit_bottom: every one of the n - 1 bottom inner nodes is written once with its two
  // 4 B child references, its 24 B box and its 12 B SAH subtree record; the splits read the codes
  // once and every sorted primitive box once; each leaf writes a 4 B count. The work-queue
  // traffic of the large tasks is not counted (it depends on the split threshold).
  term("emit_bottom+bounds_bottom", inner * (8 + 24 + 12) + n * (key + 24 + 4));
  // emit_top and bounds_top: binned SAH over the clusters; per cluster a 24 B box and a 4 B
  // count read on each of ~log2(C) levels is the dominant stream; small next to the rest.
  term("emit_top+bounds_top", c * (24 + 4) * std::max(1.0, std::log2(std::max(c, 1.0))));
  // finalize: per output node read the source node's child references, box and subtree record
  // (8 + 24 + 12 B) and write the 32 B output node; per primitive read its sorted index (4 B)
  // and write its prim_order slot (4 B).
  const double out = static_cast<double>(output_nodes);
  term("finalize", out * (8 + 24 + 12 + 32) + n * (4 + 4));
  return m;
}

}  // namespace hlbvh::bench
