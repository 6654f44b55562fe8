// Refit: new boxes for a tree whose primitives moved, keeping its topology.
#pragma once

#include "hlbvh/bvh.hpp"
#include "hlbvh/input.hpp"
#include "hlbvh/query.hpp"

namespace hlbvh {

/// Recomputes every box of `bvh` bottom-up from `new_mesh` (same triangles, moved vertices):
/// leaf boxes from their triangles, inner boxes as the union of their children, so the tree
/// passes validate(bvh, new_mesh) again. Its quality degrades as the motion grows: rebuild then.
///
/// Throws InvalidInput when new_mesh has another triangle count than the tree was built over
/// (nothing is changed then), and for a triangle of the tree with a NaN/Inf vertex or an index
/// out of range, naming it (a refit cannot exclude a primitive; the boxes are then unspecified:
/// refit again with a valid mesh or rebuild). Triangles excluded by the build stay excluded;
/// one that new_mesh makes valid is InvalidInput too, before anything changes (the tree cannot
/// take it in: rebuild).
/// An empty tree stays empty.
void refit(Bvh& bvh, const TriangleMeshView& new_mesh, const QueryOptions& options = {});

/// The same for a tree over boxes; a box with NaN/Inf or lo > hi is InvalidInput.
void refit_boxes(Bvh& bvh, const BoxesView& new_boxes, const QueryOptions& options = {});

}  // namespace hlbvh
