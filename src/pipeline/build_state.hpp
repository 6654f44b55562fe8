// Everything a build keeps between stages, in the backend's memory.
#pragma once

#include <cstdint>
#include <functional>
#include <utility>
#include <vector>

#include "core/aabb.hpp"
#include "core/sah_bins.hpp"
#include "core/subtree.hpp"
#include "hlbvh/node.hpp"
#include "pipeline/top_rotate.hpp"
#include "pipeline/tree_view.hpp"

namespace hlbvh::pipeline {

/// Parameters every stage may read, fixed before the build starts.
struct BuildParams {
  int morton_bits;
  int cluster_bits;  // of a cluster's key: Options::cluster_bits position bits, then size_bits
  int size_bits;     // the size class's bits (core::SizeField), 0 for plain Morton codes
  int extra_cluster_bits;  // Options::extra_cluster_bits, as far as the code has room
  bool fit_cells;          // Options::fit_cells
  int sah_bins;
  core::CostModel cost;
  std::uint32_t bottom_merge_size;  // Options::bottom_merge_size
  /// Top nodes of at least this many primitives are rotated (top_rotate.hpp); the stage tests
  /// set it above every count to compare the top level with their serial reference.
  std::uint32_t rotate_min_prims = kRotateMinPrims;
};

template <class B, class Key>
struct BuildState {
  template <class T>
  using Buf = typename B::template Buffer<T>;

  BuildParams params{};

  // prepare: valid primitives, compacted; `orig` maps them to input indices (empty: identity)
  std::uint32_t input_count = 0;
  std::uint32_t n = 0;
  Buf<core::Aabb> boxes;
  Buf<std::uint32_t> orig;
  core::Aabb scene{};
  core::Aabb centroid_bounds{};
  core::AreaScale area_scale{1.0f};

  // morton + sort: codes in sorted order, the compact index and box of each sorted slot
  Buf<Key> codes;
  Buf<std::uint32_t> sorted;
  Buf<core::Aabb> sorted_boxes;
  int cell_stretch[3] = {0, 0, 0};  // of the Morton frame (core/cell_stretch.hpp)
  std::uint32_t equal_neighbours = 0;

  // clusters: cluster c holds sorted slots [cluster_begin[c], cluster_begin[c + 1])
  std::uint32_t num_clusters = 0;
  int cluster_bits = 0;  // of the clusters' key, extra bits included (find_clusters)
  Buf<std::uint32_t> cluster_begin;

  // nodes: bottom inner nodes are [0, n - 1); on backends that make blocks, the block root of
  // cluster c (when its first-level task is one block) is node root_base + c, [n - 1, n - 1 + C);
  // top inner nodes are [top_base, top_base + C - 1)
  std::uint32_t root_base = 0;
  std::uint32_t top_base = 0;
  std::uint32_t node_capacity = 0;
  Buf<std::uint32_t> children;   // two references per inner node (core/refs.hpp)
  Buf<core::Aabb> node_box;
  Buf<core::Subtree> node_sub;
  Buf<LeftChild> top_left;       // by top inner node
  Buf<std::uint8_t> parallel;    // 1 for a node visited by a level pass, 0 for one built in one thread
  Buf<std::uint32_t> leaf_count; // by first sorted slot of a leaf
  Buf<std::uint32_t> external;   // cluster roots [0, C), then the tree root at C
  Buf<Node> blocks;              // bottom tasks built depth-first (backends with kBottomBlock > 0)
  Buf<std::uint32_t> block_at;   // by block root id (below top_base): its position in `blocks`

  // the inner nodes of each level, bottom level (by depth below a cluster root) and top level
  Buf<std::uint32_t> bottom_levels;
  std::vector<std::uint32_t> bottom_level_offsets;
  Buf<std::uint32_t> top_levels;
  std::vector<std::uint32_t> top_level_offsets;

  // cluster boxes and subtrees, inputs of the top level
  Buf<core::Aabb> cluster_box;
  Buf<core::Vec3> cluster_centroid;
  Buf<std::uint32_t> cluster_prims;

  // finalize
  std::uint32_t root = 0;
  Buf<NodePlace> node_place;
  Buf<Node> out_nodes;
  Buf<std::uint32_t> out_prims;
  /// Where finalize writes instead of out_nodes / out_prims, when set: memory the caller owns
  /// and the backend can write (the CPU backend writes straight into the returned Bvh).
  std::function<std::pair<Node*, std::uint32_t*>(std::uint32_t nodes, std::uint32_t prims)> output_memory;
  std::uint32_t out_node_count = 0;
};

template <class B, class Key>
ClusterRecords cluster_records(BuildState<B, Key>& s) {
  return {s.cluster_box.data(), s.cluster_centroid.data(), s.cluster_prims.data()};
}

template <class B, class Key>
TreeView tree_view(BuildState<B, Key>& s) {
  return TreeView{s.children.data(), s.node_box.data(), s.node_sub.data(), s.leaf_count.data(),
                  s.sorted_boxes.data(), s.top_left.data(), s.top_base, s.params.cost, s.area_scale,
                  s.params.bottom_merge_size, s.params.rotate_min_prims};
}

}  // namespace hlbvh::pipeline
