// References between nodes while the tree is being built.
//
// Inner nodes are numbered by where they split, so numbering needs no atomics and is the same on
// every run: a node over sorted primitives [b, e) that splits at m is inner node m - 1 (each split
// position belongs to exactly one node). Top-level nodes, which split ranges of clusters, follow
// after the n - 1 bottom slots. A leaf is named by its first sorted primitive.
#pragma once

#include <cstdint>

#include "hlbvh/config.hpp"

namespace hlbvh::core {

inline constexpr std::uint32_t kLeafRef = 0x80000000u;
inline constexpr std::uint32_t kInvalid = 0xffffffffu;

HLBVH_HD inline std::uint32_t leaf_ref(std::uint32_t first_sorted) { return kLeafRef | first_sorted; }
HLBVH_HD inline bool is_leaf_ref(std::uint32_t ref) { return (ref & kLeafRef) != 0; }
HLBVH_HD inline std::uint32_t ref_index(std::uint32_t ref) { return ref & ~kLeafRef; }

/// Where a task writes the reference to the node it becomes: one of the two child words of its
/// parent (2 * parent + side), or an external slot (a cluster root, the tree root).
inline constexpr std::uint32_t kExternalSlot = 0x80000000u;
HLBVH_HD inline std::uint32_t child_slot(std::uint32_t parent, std::uint32_t side) { return 2u * parent + side; }
HLBVH_HD inline std::uint32_t external_slot(std::uint32_t i) { return kExternalSlot | i; }

/// Stores `ref` into the slot: `children` holds two words per inner node, `external` the rest.
HLBVH_HD inline void store_ref(std::uint32_t slot, std::uint32_t ref, std::uint32_t* children,
                               std::uint32_t* external) {
  if (slot & kExternalSlot)
    external[slot & ~kExternalSlot] = ref;
  else
    children[slot] = ref;
}

}  // namespace hlbvh::core
