// SAH bookkeeping of a subtree, combined bottom-up. It decides which subtrees become leaves:
// a subtree of at most max_leaf_size primitives is collapsed when one leaf costs no more.
#pragma once

#include <cstdint>

#include "hlbvh/config.hpp"

namespace hlbvh::core {

struct CostModel {
  float traversal;
  float intersection;
  std::uint32_t max_leaf_size;
};

struct Subtree {
  float cost;           // SAH cost in scene area units (not normalised by the root)
  std::uint32_t prims;  // primitives below
  std::uint32_t size;   // output nodes: 1 for a leaf or a collapsed subtree
};

HLBVH_HD inline Subtree leaf_subtree(std::uint32_t count, float area, const CostModel& m) {
  return {m.intersection * static_cast<float>(count) * area, count, 1u};
}

/// Combines two children under a node of the given area. Sets `collapsed` when the node is
/// better as one leaf.
HLBVH_HD inline Subtree combine(const Subtree& l, const Subtree& r, float area, const CostModel& m,
                                bool& collapsed) {
  const std::uint32_t prims = l.prims + r.prims;
  const float split_cost = m.traversal * area + l.cost + r.cost;
  const float leaf_cost = m.intersection * static_cast<float>(prims) * area;
  collapsed = prims <= m.max_leaf_size && leaf_cost <= split_cost;
  if (collapsed) return {leaf_cost, prims, 1u};
  return {split_cost, prims, 1u + l.size + r.size};
}

}  // namespace hlbvh::core
