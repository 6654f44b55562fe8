// The result of a build: flat nodes, primitive order and statistics.
#pragma once

#include <cstddef>
#include <cstdint>
#include <map>
#include <string>
#include <utility>
#include <vector>

#include "hlbvh/node.hpp"
#include "hlbvh/output_allocator.hpp"

namespace hlbvh {

/// Statistics of one build. Times are wall-clock milliseconds.
struct BuildStats {
  std::size_t input_primitives = 0;  ///< primitives given
  std::size_t excluded = 0;          ///< primitives dropped for NaN/Inf or inverted boxes
  std::size_t clusters = 0;          ///< clusters of the top level (0 for the sweep builder)
  int cluster_bits = 0;              ///< Morton bits of a cluster's key: cells, extra bits, size class
  int cell_stretch[3] = {0, 0, 0};   ///< log2 of each axis's Morton cell edge over the shortest's (Options::fit_cells)
  double morton_collision_rate = 0;  ///< fraction of sorted neighbours with equal Morton codes
  std::vector<std::pair<std::string, double>> stages_ms;  ///< stage name and time, in order
  double build_ms = 0;               ///< sum of the stages
  std::size_t peak_bytes = 0;        ///< peak of the build's working memory, output included
  std::string builder;               ///< "hlbvh" or "sweep"
  std::string backend;               ///< "cpu" or "cuda"
};

/// A bounding volume hierarchy in the output format of docs/FORMAT.md.
struct Bvh {
  OutputVector<Node> nodes;               ///< depth-first, root at 0; empty when no primitive is valid
  OutputVector<std::uint32_t> prim_order; ///< input primitive index of each leaf slot
  std::uint32_t max_leaf_size = 0;       ///< the bound the builder honoured
  std::size_t input_primitives = 0;      ///< primitives given to the build (valid or not)
  BuildStats stats;

  [[nodiscard]] bool empty() const { return nodes.empty(); }
};

/// Shape of a tree: counts, depth and leaf sizes.
struct TreeShape {
  std::size_t nodes = 0;
  std::size_t leaves = 0;
  std::size_t max_depth = 0;  ///< the root has depth 0
  std::map<std::uint32_t, std::size_t> leaf_size_histogram;  ///< leaf size -> number of leaves
};

/// Walks the tree once; assumes `validate` passes.
[[nodiscard]] TreeShape tree_shape(const Bvh& bvh);

/// SAH cost with traversal cost 1 and intersection cost 1, each node's surface area divided by
/// the root's: sum over inner nodes of area ratio, plus sum over leaves of count * area ratio.
/// Computed in double precision. 0 for an empty BVH.
[[nodiscard]] double sah_cost(const Bvh& bvh);

}  // namespace hlbvh
