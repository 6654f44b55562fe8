// The ray benchmark's part of the report: its markdown table and its JSON.
#pragma once

#include <nlohmann/json.hpp>
#include <vector>

#include "results.hpp"

namespace hlbvh::bench {

/// The ray table (nothing when no mesh has ray rows), and one line per ray set below it.
void print_ray_markdown(const RunInfo& info, const std::vector<MeshResult>& meshes);

/// The ray sets and rows of one mesh: {"ray_sets": [...], "rays": [...]}.
[[nodiscard]] nlohmann::ordered_json ray_json(const MeshResult& m);

}  // namespace hlbvh::bench
