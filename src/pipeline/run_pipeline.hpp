// The whole HLBVH build: the eight stages in order, each timed, on any backend.
#pragma once

#include <chrono>
#include <string>
#include <utility>
#include <vector>

#include "hlbvh/bvh.hpp"
#include "pipeline/bounds.hpp"
#include "pipeline/build_state.hpp"
#include "pipeline/clusters.hpp"
#include "pipeline/emit_bottom.hpp"
#include "pipeline/emit_top.hpp"
#include "pipeline/finalize.hpp"
#include "pipeline/morton_codes.hpp"
#include "pipeline/prepare.hpp"
#include "pipeline/sort_primitives.hpp"

namespace hlbvh::pipeline {

/// Wall-clock stage timer; the backend is synchronised so that device work is counted.
template <class B>
class StageTimer {
 public:
  explicit StageTimer(B& be) : be_(be), last_(std::chrono::steady_clock::now()) {}
  void lap(const char* name) {
    be_.synchronize();
    const auto now = std::chrono::steady_clock::now();
    stages_.emplace_back(name, std::chrono::duration<double, std::milli>(now - last_).count());
    last_ = now;
  }
  std::vector<std::pair<std::string, double>>& stages() { return stages_; }

 private:
  B& be_;
  std::chrono::steady_clock::time_point last_;
  std::vector<std::pair<std::string, double>> stages_;
};

/// What a finished pipeline leaves for the caller to copy out.
struct PipelineOutcome {
  std::uint32_t bad_index_primitive = core::kInvalid;  // an index out of range: nothing was built
  std::uint32_t valid = 0;
  std::uint32_t clusters = 0;
  int cluster_bits = 0;
  int cell_stretch[3] = {0, 0, 0};
  std::uint32_t equal_neighbours = 0;
  std::vector<std::pair<std::string, double>> stages_ms;
};

/// Runs every stage; the output stays in `s.out_nodes` / `s.out_prims` in backend memory.
template <class B, class Key, class Src>
PipelineOutcome run_pipeline(B& be, const Src& src, const BuildParams& params, BuildState<B, Key>& s) {
  PipelineOutcome r;
  s.params = params;
  StageTimer<B> timer(be);
  r.bad_index_primitive = prepare(be, src, s);
  if (r.bad_index_primitive != core::kInvalid) return r;
  timer.lap("prepare");
  r.valid = s.n;
  if (s.n == 0) {
    r.stages_ms = std::move(timer.stages());
    return r;
  }
  compute_morton_codes(be, s);
  timer.lap("morton");
  sort_primitives(be, s);
  timer.lap("sort");
  find_clusters(be, s);
  timer.lap("clusters");
  emit_bottom(be, s);
  timer.lap("emit_bottom");
  bottom_bounds(be, s);
  timer.lap("bounds_bottom");
  emit_top(be, s);
  timer.lap("emit_top");
  top_bounds(be, s);
  timer.lap("bounds_top");
  finalize(be, s);
  timer.lap("finalize");
  r.clusters = s.num_clusters;
  r.cluster_bits = s.cluster_bits;
  for (int a = 0; a < 3; ++a) r.cell_stretch[a] = s.cell_stretch[a];
  r.equal_neighbours = s.equal_neighbours;
  r.stages_ms = std::move(timer.stages());
  return r;
}

}  // namespace hlbvh::pipeline
