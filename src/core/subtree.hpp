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

inline constexpr std::uint32_t kNotContiguous = 0xffffffffu;

struct Subtree {
  float cost;           // SAH cost in scene area units (not normalised by the root)
  std::uint32_t prims;  // primitives below
  std::uint32_t size;   // output nodes: 1 for a leaf or a collapsed subtree
  std::uint32_t first;  // first sorted slot when the primitives below are one sorted range
                        // (always so in the bottom level), else kNotContiguous
};

HLBVH_HD inline Subtree leaf_subtree(std::uint32_t count, float area, const CostModel& m, std::uint32_t first) {
  return {m.intersection * static_cast<float>(count) * area, count, 1u, first};
}

/// Combines two children under a node of the given area, the union's first slot given. Sets
/// `collapsed` when the node is better as one leaf.
HLBVH_HD inline Subtree combine_from(const Subtree& l, const Subtree& r, std::uint32_t first, float area,
                                     const CostModel& m, bool& collapsed) {
  const std::uint32_t prims = l.prims + r.prims;
  const float split_cost = m.traversal * area + l.cost + r.cost;
  const float leaf_cost = m.intersection * static_cast<float>(prims) * area;
  collapsed = prims <= m.max_leaf_size && leaf_cost <= split_cost;
  if (collapsed) return {leaf_cost, prims, 1u, first};
  return {split_cost, prims, 1u + l.size + r.size, first};
}

/// combine_from with the union's first slot: l's when r continues l's range, else none.
HLBVH_HD inline Subtree combine(const Subtree& l, const Subtree& r, float area, const CostModel& m,
                                bool& collapsed) {
  const std::uint32_t first = (l.first != kNotContiguous && r.first == l.first + l.prims) ? l.first : kNotContiguous;
  return combine_from(l, r, first, area, m, collapsed);
}

/// combine() for two subtrees over adjacent sorted ranges, r starting where l ends (every pair a
/// bottom block joins): the union is contiguous from l.first, so no test is needed.
HLBVH_HD inline Subtree combine_adjacent(const Subtree& l, const Subtree& r, float area, const CostModel& m,
                                         bool& collapsed) {
  return combine_from(l, r, l.first, area, m, collapsed);
}

}  // namespace hlbvh::core
