// Build options: one plain struct with documented defaults, plus named presets.
#pragma once

#include <string>

namespace hlbvh {

/// Which hardware runs the build.
enum class Backend {
  cpu,   ///< oneTBB threads on the host
  cuda,  ///< an NVIDIA GPU (only when the library was built with CUDA and a device is present)
  automatic,  ///< the GPU when one is present, else the CPU
};

/// Options of the HLBVH build. `check_options` rejects every value that cannot be honoured.
struct Options {
  /// Bits of the Morton code: 63 (21 per axis) or 30 (10 per axis). 30-bit cells are too
  /// coarse for scenes whose detail is far finer than their extent (84% of the cocoa temple's
  /// primitives share a 30-bit code, see `BuildStats::morton_collision_rate`), and those runs
  /// cost a partition pass per level; 63 bits cost little more to sort on the CPU (a 32-bit
  /// radix sort, then short runs in cache) and give the same quality (docs/PERFORMANCE.md).
  int morton_bits = 63;
  /// Top Morton bits that define a cluster's cell (the seed used 15; with cubic Morton cells 20
  /// keeps the SAH within 1.10x of a full sweep on the shared meshes, 18 and 19 did not on
  /// evenly tessellated ones: docs/PERFORMANCE.md). 0 puts every primitive in one cell (with
  /// `size_bits` 0 a pure spatial-median build); `morton_bits` makes every distinct code its
  /// own cluster.
  int cluster_bits = 20;
  /// Up to this many cluster bits more than `cluster_bits` (0 to 4), taken one at a time while
  /// the mean cluster holds more than 24 primitives: a dense mesh (many primitives per cell)
  /// gets finer cells, so that the SAH top level rather than the spatial median builds more of
  /// its tree. A 1.28M-triangle sphere went from 1.105x to 1.091x the full sweep's SAH with
  /// it; meshes whose clusters are small keep their cells (docs/PERFORMANCE.md, change 59).
  /// `BuildStats::cluster_bits` reports the bits used; `cluster_bits` 0 keeps one cluster.
  int extra_cluster_bits = 2;
  /// Bits of each primitive's size class in its Morton code, right after the cell's
  /// `cluster_bits` (extended Morton codes, after Vinkler et al. 2017), 0 to 3 (fewer where
  /// `morton_bits - cluster_bits` leaves less room). A cluster is then a cell and a size class,
  /// the classes set by the cell's edge e: one bit splits boxes of at least 2e from smaller
  /// ones, two bits give [4e, inf), [2e, 4e), [e, 2e) and below e. The SAH top level then
  /// places a cell's large triangles apart from its small ones instead of the spatial median
  /// mixing them: SAH 3% lower on samurai_monastery and a city scene, 7% on a soup of mixed
  /// sizes, the same on evenly tessellated meshes, for a few percent more clusters and ~30
  /// instructions per primitive in the Morton stage (docs/PERFORMANCE.md, change 58). 0 (the
  /// balanced default, which is tuned for build speed) gives plain Morton codes; the fast
  /// preset uses 2, the quality preset 1.
  int size_bits = 0;
  /// Morton cells stretched along an axis where the primitives are typically long: an axis
  /// whose mean log2 extent (each primitive's relative to its own longest) exceeds the middle
  /// axis's by d gets cells 2^floor(d + 1/4) times longer, up to 8 (core/cell_stretch.hpp),
  /// from a sample of the primitives. The spatial median and the clusters then cut across
  /// such primitives later instead of separating boxes that overlap anyway: SAH 1.28x -> 1.13x
  /// the full sweep on a height field whose noise is three times its vertex spacing. Scenes
  /// without such an axis (every shared mesh) keep cubic cells and the same tree.
  /// `BuildStats::cell_stretch` reports the stretch chosen.
  bool fit_cells = true;
  /// Bins per axis of the binned-SAH top level over the clusters, 2 to 64.
  int sah_bins = 16;
  /// Bottom-level ranges of 2 to this many primitives (at most 32) are built bottom-up by
  /// merging nearest neighbours (locally-ordered clustering) instead of by the spatial median
  /// of their Morton codes: 1-4% lower SAH for about half again the build time
  /// (docs/PERFORMANCE.md). 0 turns it off, else 2 to 32; the quality preset uses 32.
  int bottom_merge_size = 0;
  /// Largest number of primitives in one leaf, 1 to 1024. Leaves are chosen by SAH below it.
  int max_leaf_size = 8;
  /// SAH cost of visiting an inner node and of intersecting one primitive. They steer the
  /// choice of leaves and the top-level splits; `sah_cost()` of the result always uses 1 and 1.
  float traversal_cost = 1.0f;
  float intersection_cost = 1.0f;
  /// Worker threads for the CPU backend; 0 means all cores, at most kMaxThreads.
  int threads = 0;
  Backend backend = Backend::cpu;
};

/// The most worker threads a build or a query batch may ask for (Options::threads,
/// QueryOptions::threads).
inline constexpr int kMaxThreads = 4096;

/// Named trade-offs between build speed and tree quality.
enum class Preset { fast, balanced, quality };

/// The options of a preset. `balanced` equals a default-constructed `Options`.
[[nodiscard]] Options preset_options(Preset preset);

/// Parses "fast", "balanced" or "quality"; throws InvalidOption otherwise.
[[nodiscard]] Preset parse_preset(const std::string& name);

/// Throws InvalidOption naming the first field whose value cannot be honoured.
void check_options(const Options& options);

}  // namespace hlbvh
