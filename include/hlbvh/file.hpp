// The binary file format of a whole BVH (docs/FORMAT.md).
#pragma once

#include <string>

#include "hlbvh/bvh.hpp"

namespace hlbvh {

inline constexpr char kFileMagic[8] = {'H', 'L', 'B', 'V', 'H', 'B', 'I', 'N'};
inline constexpr unsigned kFileVersion = 1;

/// Writes header, nodes and primitive order. Throws Error when the file cannot be written.
void save_bvh(const Bvh& bvh, const std::string& path);

/// Reads a file written by save_bvh. Throws InvalidInput for a file that is not such a file,
/// has another version, is truncated, or whose tree breaks the layout the queries rely on
/// (docs/FORMAT.md: depth-first preorder, leaves tiling prim_order, primitive indices below the
/// input count). Whether boxes hold their primitives needs the mesh: validate(). Statistics are
/// not stored.
[[nodiscard]] Bvh load_bvh(const std::string& path);

}  // namespace hlbvh
