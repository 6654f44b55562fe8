// The benchmark's output: a markdown table on stdout and the same data as JSON.
#pragma once

#include <string>
#include <vector>

#include "results.hpp"

namespace hlbvh::bench {

void print_markdown(const RunInfo& info, const std::vector<MeshResult>& meshes);

/// Throws std::runtime_error when the file cannot be written.
void write_json(const std::string& path, const RunInfo& info, const std::vector<MeshResult>& meshes);

}  // namespace hlbvh::bench
