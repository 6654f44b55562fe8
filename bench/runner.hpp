// One builder on one mesh, driven run by run, so that the benchmark can interleave builders:
// each repetition runs every builder once, and slow spells of a shared machine hit all of them
// alike instead of the one that happened to be running.
#pragma once

#include <string>

#include "hlbvh/bvh.hpp"
#include "results.hpp"

namespace hlbvh::bench {

class Runner {
 public:
  virtual ~Runner() = default;
  /// The row name: hlbvh, embree-commit-low, ...
  [[nodiscard]] virtual std::string name() const = 0;
  /// One build from scratch; returns the milliseconds of the timed part only.
  virtual double run_once() = 0;
  /// After the last run: the row without its times (SAH, validation, nodes, what was timed),
  /// from the tree of the last run.
  [[nodiscard]] virtual BuilderResult finish() = 0;
  /// After finish(): the last run's tree in our format, moved out, for the ray benchmark; empty
  /// where the tree is not readable (embree-commit-*) or failed validation.
  [[nodiscard]] virtual Bvh take_tree() { return {}; }
};

}  // namespace hlbvh::bench
