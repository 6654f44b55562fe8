// The pointer tree that rtcBuildBVH builds through our callbacks, and its conversion into the
// flat depth-first Node format of docs/FORMAT.md.
#pragma once

#include <embree3/rtcore.h>

#include <cstddef>
#include <string>

#include "hlbvh/bvh.hpp"

namespace hlbvh::bench {

/// Sets createNode, setNodeChildren, setNodeBounds and createLeaf. The callbacks run on many
/// threads at once: they allocate only through rtcThreadLocalAlloc and touch only the node they
/// are given, so they share no state.
void set_tree_callbacks(RTCBuildArguments& args);

/// Converts the tree under `root` (what rtcBuildBVH returned) into our format: preorder, left
/// child next, leaves' primIDs tiling prim_order. Node boxes are the child bounds Embree passed
/// to setNodeBounds (the root's: the union of its children's), so validate() checks Embree's
/// boxes, not boxes recomputed here. `error` is set (and the Bvh left partial) when the tree has
/// a node with other than two children.
[[nodiscard]] Bvh to_bvh(const void* root, std::size_t input_primitives, unsigned max_leaf_size,
                         std::string& error);

}  // namespace hlbvh::bench
