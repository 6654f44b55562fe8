// Counts, depth and leaf sizes of a tree, walked once from the root.
#include <cstddef>
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "hlbvh/bvh.hpp"
#include "hlbvh/errors.hpp"

namespace hlbvh {

TreeShape tree_shape(const Bvh& bvh) {
  TreeShape shape;
  if (bvh.nodes.empty()) return shape;
  const std::size_t n = bvh.nodes.size();
  // An explicit stack: a degenerate tree can be as deep as it has leaves, too deep to recurse.
  std::vector<std::pair<std::uint32_t, std::size_t>> stack;  // node index, depth
  stack.emplace_back(0u, 0u);
  while (!stack.empty()) {
    const auto [index, depth] = stack.back();
    stack.pop_back();
    // The caller should have validated; these checks only keep a broken tree from reading out
    // of bounds or looping forever.
    if (index >= n) {
      throw InvalidInput("tree_shape: child index " + std::to_string(index) + " out of range (" +
                         std::to_string(n) + " nodes)");
    }
    if (++shape.nodes > n) {
      throw InvalidInput("tree_shape: a node is reached twice (cycle or shared subtree)");
    }
    if (depth > shape.max_depth) shape.max_depth = depth;
    const Node& node = bvh.nodes[index];
    if (is_leaf(node)) {
      ++shape.leaves;
      ++shape.leaf_size_histogram[leaf_count(node)];
    } else {
      // Right first, so the left subtree is walked first, as in the depth-first layout.
      stack.emplace_back(right_child(node), depth + 1);
      stack.emplace_back(left_child(node), depth + 1);
    }
  }
  return shape;
}

}  // namespace hlbvh
