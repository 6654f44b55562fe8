// What `hlbvh build` reports, as a readable table or as one JSON object.
#pragma once

#include <cstddef>
#include <string>

#include "hlbvh/bvh.hpp"
#include "hlbvh/options.hpp"

namespace hlbvh::cli {

struct BuildReport {
  std::string mesh;
  std::size_t triangles = 0;
  double load_ms = 0;
  std::string preset;
  Options options;
  int threads = 0;  ///< worker threads actually used (options.threads resolved)
  int repeat = 0;   ///< timed runs, the warm-up not counted
  BuildStats stats; ///< the median run, with each stage's median time
  double sah_cost = 0;
  TreeShape shape;
  std::string out;  ///< where the tree was saved; empty when not saved
};

void print_table(const BuildReport& report);
void print_json(const BuildReport& report);

}  // namespace hlbvh::cli
