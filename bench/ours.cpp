// Timing our builders. The clock covers the whole hlbvh::build call (thread arena, every stage,
// the copy into the returned Bvh); freeing the previous tree happens before the clock starts.
#include "ours.hpp"

#include <utility>

#include "hlbvh/build.hpp"
#include "hlbvh/validate.hpp"
#include "timing.hpp"

namespace hlbvh::bench {

namespace {

void describe_tree(const Bvh& bvh, const Mesh& mesh, BuilderResult& r) {
  r.sah = sah_cost(bvh);
  r.nodes = bvh.nodes.size();
  const ValidationResult v = validate(bvh, mesh.view());
  r.validation = v ? "ok" : v.message;
}

}  // namespace

BuilderResult run_hlbvh(const Mesh& mesh, const Options& options, int repeat, MeshResult& out) {
  BuilderResult r;
  r.builder = "hlbvh";
  r.timed = "hlbvh::build call";
  Bvh bvh = build(mesh.view(), options);  // warm-up: page faults, thread pool start, caches
  std::vector<BuildStats> runs;
  for (int i = 0; i < repeat; ++i) {
    bvh = Bvh{};  // free the previous tree first, outside the clock
    const auto t0 = Clock::now();
    bvh = build(mesh.view(), options);
    r.runs_ms.push_back(ms_since(t0));
    runs.push_back(bvh.stats);
  }
  r.ms = median(r.runs_ms);

  // Each stage's median over the runs (stages appear in the same order in every run).
  out.stages_ms.clear();
  for (std::size_t s = 0; s < runs.front().stages_ms.size(); ++s) {
    std::vector<double> t;
    for (const BuildStats& st : runs) {
      if (s < st.stages_ms.size()) t.push_back(st.stages_ms[s].second);
    }
    out.stages_ms.emplace_back(runs.front().stages_ms[s].first, median(std::move(t)));
  }
  std::vector<double> sums;
  for (const BuildStats& st : runs) sums.push_back(st.build_ms);
  out.stages_sum_ms = median(std::move(sums));
  out.clusters = bvh.stats.clusters;
  describe_tree(bvh, mesh, r);  // the builder is deterministic: the last tree stands for all
  return r;
}

BuilderResult run_sweep(const Mesh& mesh, const Options& options) {
  BuilderResult r;
  r.builder = "sweep";
  r.timed = "hlbvh::build_sweep call, once, serial";
  const auto t0 = Clock::now();
  const Bvh bvh = build_sweep(mesh.view(), options);
  r.ms = ms_since(t0);
  r.runs_ms = {r.ms};
  describe_tree(bvh, mesh, r);
  return r;
}

}  // namespace hlbvh::bench
