// Argument checks shared by the subcommands (CLI11 validators).
#pragma once

#include <CLI/CLI.hpp>

#include <string>

namespace hlbvh::cli {

/// An output path that is not empty (an empty one saved nothing and exited 0).
inline const CLI::Validator kNonEmptyPath(
    [](const std::string& s) { return s.empty() ? std::string("an empty path") : std::string(); }, "PATH");

}  // namespace hlbvh::cli
