// The 32-byte output node. The encoding is the public contract documented in docs/FORMAT.md.
#pragma once

#include <cstdint>

#include "hlbvh/config.hpp"

namespace hlbvh {

/// One node of the flat depth-first output.
///
/// Inner node: `a` is the index of the left child, `b` the index of the right child
/// (both below 2^31; in the depth-first layout the left child is always the next node).
/// Leaf: `a` is the first slot in `prim_order`, `b` is `kLeafFlag | count`.
struct Node {
  float lo[3];
  float hi[3];
  std::uint32_t a;
  std::uint32_t b;
};
static_assert(sizeof(Node) == 32, "the node format is 32 bytes");

inline constexpr std::uint32_t kLeafFlag = 0x80000000u;

HLBVH_HD inline bool is_leaf(const Node& n) { return (n.b & kLeafFlag) != 0; }
HLBVH_HD inline std::uint32_t leaf_first(const Node& n) { return n.a; }
HLBVH_HD inline std::uint32_t leaf_count(const Node& n) { return n.b & ~kLeafFlag; }
HLBVH_HD inline std::uint32_t left_child(const Node& n) { return n.a; }
HLBVH_HD inline std::uint32_t right_child(const Node& n) { return n.b; }

}  // namespace hlbvh
