// Timing our builders.
#include "ours.hpp"

#include <utility>

#include "hlbvh/build.hpp"
#include "hlbvh/validate.hpp"
#include "timing.hpp"

namespace hlbvh::bench {

void describe_tree(const Bvh& bvh, const Mesh& mesh, BuilderResult& r) {
  r.sah = sah_cost(bvh);
  r.nodes = bvh.nodes.size();
  const ValidationResult v = validate(bvh, mesh.view());
  r.validation = v ? "ok" : v.message;
}

double HlbvhRunner::run_once() {
  last_ = Bvh{};  // free the previous tree first, outside the clock
  const auto t0 = Clock::now();
  last_ = build(mesh_.view(), options_);
  const double ms = ms_since(t0);
  runs_.push_back(last_.stats);
  return ms;
}

BuilderResult HlbvhRunner::finish() {
  BuilderResult r;
  r.builder = name();
  r.timed = "hlbvh::build call (freeing the previous tree not timed)";
  describe_tree(last_, mesh_, r);  // the builder is deterministic: the last tree stands for all
  valid_ = r.validation == "ok";
  return r;
}

Bvh HlbvhRunner::take_tree() { return valid_ ? std::move(last_) : Bvh{}; }

void HlbvhRunner::stage_stats(MeshResult& out) const {
  out.stages_ms.clear();
  if (runs_.size() < 2) return;
  const std::vector<BuildStats> timed(runs_.begin() + 1, runs_.end());  // skip the warm-up
  for (std::size_t s = 0; s < timed.front().stages_ms.size(); ++s) {
    std::vector<double> t;
    for (const BuildStats& st : timed) {
      if (s < st.stages_ms.size()) t.push_back(st.stages_ms[s].second);
    }
    out.stages_ms.emplace_back(timed.front().stages_ms[s].first, median(std::move(t)));
  }
  std::vector<double> sums;
  for (const BuildStats& st : timed) sums.push_back(st.build_ms);
  out.stages_sum_ms = median(std::move(sums));
  out.clusters = timed.back().clusters;
}

BuilderResult run_sweep(const Mesh& mesh, const Options& options, Bvh* tree) {
  BuilderResult r;
  r.builder = "sweep";
  r.timed = "hlbvh::build_sweep call, once, serial";
  const auto t0 = Clock::now();
  Bvh bvh = build_sweep(mesh.view(), options);
  r.ms = ms_since(t0);
  r.runs_ms = {r.ms};
  describe_tree(bvh, mesh, r);
  if (tree) *tree = r.validation == "ok" ? std::move(bvh) : Bvh{};
  return r;
}

}  // namespace hlbvh::bench
