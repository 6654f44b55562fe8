// The subcommands of the CLI: their arguments and their entry points.
#pragma once

#include <optional>
#include <string>

namespace CLI {
class App;
}

namespace hlbvh::cli {

struct BuildArgs {
  std::string mesh;
  std::string out;  // empty: not saved
  bool json = false;
  std::string builder = "hlbvh";
  std::string preset = "balanced";
  std::string backend = "cpu";
  int repeat = 1;
  // Overrides of the preset, set only when given on the command line.
  std::optional<int> threads, max_leaf_size, cluster_bits, extra_cluster_bits, size_bits, morton_bits, sah_bins, bottom_merge_size;
  bool cubic_cells = false;  // Options::fit_cells off
};

struct ValidateArgs {
  std::string bvh_file;
  std::string mesh;
};

/// Register the subcommands on the app, filling `args` when they are parsed.
CLI::App* add_build_command(CLI::App& app, BuildArgs& args);
CLI::App* add_validate_command(CLI::App& app, ValidateArgs& args);

/// Run a parsed command and return the process exit code; failures are thrown.
int run_build(const BuildArgs& args);
int run_validate(const ValidateArgs& args);

}  // namespace hlbvh::cli
