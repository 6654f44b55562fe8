// Timing the traversers on the ray sets, and comparing their answers.
#include "ray_bench.hpp"

#include <fmt/core.h>

#include <algorithm>
#include <cmath>

#include "rays.hpp"
#include "timing.hpp"

namespace hlbvh::bench {

namespace {

const char* const kReferenceTraverser = "rtcIntersect1";
const char* const kReferenceTree = "embree-commit-medium";

struct Comparison {
  std::size_t differing = 0;  ///< rays with another primitive (a miss counts as one)
  std::size_t ties = 0;       ///< of those, both hit at the same point up to float precision
};

// A tie: both hit, and the two t differ by at most 1e-5 of the hit point's coordinate magnitude
// (|origin| + t, unit directions). Such hits are on a shared edge, or on coincident triangles
// (stk_cocoa_temple has double-sided duplicates: the same vertices in another order), where the
// tie rule of docs/QUERIES.md picks one and Embree another.
bool tie(const Ray& ray, const RayHit& a, const RayHit& b) {
  if (a.prim == kNoPrim || b.prim == kNoPrim) return false;
  const float origin = std::max({std::abs(ray.origin[0]), std::abs(ray.origin[1]), std::abs(ray.origin[2])});
  return std::abs(a.t - b.t) <= 1e-5f * (origin + std::max(a.t, b.t));
}

Comparison compare(const std::vector<Ray>& rays, const std::vector<RayHit>& a, const std::vector<RayHit>& b) {
  Comparison c;
  for (std::size_t i = 0; i < a.size(); ++i) {
    if (a[i].prim == b[i].prim) continue;
    ++c.differing;
    if (tie(rays[i], a[i], b[i])) ++c.ties;
  }
  return c;
}

std::size_t count_hits(const std::vector<RayHit>& hits) {
  return static_cast<std::size_t>(
      std::count_if(hits.begin(), hits.end(), [](const RayHit& h) { return h.prim != kNoPrim; }));
}

// One warm-up trace per tracer (its hits are kept for the comparison; every traverser is
// deterministic), then `repeat` rounds in which each tracer traces once, each round starting one
// tracer later, into one shared scratch buffer.
std::vector<RayRow> time_set(const RaySet& set, const std::vector<Tracer*>& tracers, int repeat) {
  std::vector<std::vector<RayHit>> answers(tracers.size());
  for (std::size_t i = 0; i < tracers.size(); ++i) tracers[i]->trace(set.rays, answers[i]);
  std::vector<std::vector<double>> times(tracers.size());
  std::vector<RayHit> scratch(set.rays.size());
  for (int k = 0; k < repeat; ++k) {
    for (std::size_t j = 0; j < tracers.size(); ++j) {
      const std::size_t i = (j + static_cast<std::size_t>(k)) % tracers.size();
      times[i].push_back(tracers[i]->trace(set.rays, scratch));
    }
  }

  const std::vector<RayHit>* reference = nullptr;
  const std::vector<RayHit>* ours_hlbvh = nullptr;
  for (std::size_t i = 0; i < tracers.size(); ++i) {
    if (tracers[i]->traverser() == kReferenceTraverser && tracers[i]->tree() == kReferenceTree)
      reference = &answers[i];
    if (tracers[i]->traverser() == "hlbvh::intersect" && tracers[i]->tree() == "hlbvh") ours_hlbvh = &answers[i];
  }
  std::vector<RayRow> rows;
  for (std::size_t i = 0; i < tracers.size(); ++i) {
    RayRow r;
    r.ray_set = set.name;
    r.traverser = tracers[i]->traverser();
    r.tree = tracers[i]->tree();
    r.rays = set.rays.size();
    r.runs_ms = times[i];
    r.ms = median(times[i]);
    r.hits = count_hits(answers[i]);
    r.nodes_per_ray = tracers[i]->nodes_per_ray();
    r.prims_per_ray = tracers[i]->prims_per_ray();
    if (reference) {
      const Comparison c = compare(set.rays, answers[i], *reference);
      r.differing = c.differing;
      r.differing_ties = c.ties;
    }
    if (ours_hlbvh) r.differing_from_hlbvh = compare(set.rays, answers[i], *ours_hlbvh).differing;
    r.timed = tracers[i]->timed();
    rows.push_back(std::move(r));
  }
  return rows;
}

}  // namespace

std::string OurTracer::timed() const {
  return "hlbvh::intersect call with QueryOptions{threads} and a QueryStats (its task_arena, the batch, the totals)";
}

double OurTracer::trace(const std::vector<Ray>& rays, std::vector<RayHit>& hits) {
  hits.resize(rays.size());
  QueryOptions options;
  options.backend = Backend::cpu;
  options.threads = threads_;
  QueryStats stats;
  const auto t0 = Clock::now();
  intersect(bvh_, mesh_.view(), rays.data(), rays.size(), hits.data(), &stats, options);
  const double ms = ms_since(t0);
  const double n = rays.empty() ? 1.0 : static_cast<double>(rays.size());
  nodes_per_ray_ = static_cast<double>(stats.nodes_visited) / n;
  prims_per_ray_ = static_cast<double>(stats.prims_tested) / n;
  return ms;
}

void bench_rays(const Mesh& mesh, std::vector<std::pair<std::string, Bvh>> trees,
                std::vector<std::unique_ptr<Tracer>> embree, const RayBenchSettings& settings, MeshResult& out) {
  std::vector<std::unique_ptr<Tracer>> owned;
  for (auto& [name, bvh] : trees)
    if (!bvh.empty()) owned.push_back(std::make_unique<OurTracer>(name, std::move(bvh), mesh, settings.threads));
  for (auto& t : embree) owned.push_back(std::move(t));
  std::vector<Tracer*> tracers;
  for (auto& t : owned) tracers.push_back(t.get());

  std::vector<RaySet> sets;
  sets.push_back(primary_rays(mesh, settings.width, settings.height));
  sets.push_back(diffuse_rays(mesh, settings.diffuse, settings.seed));
  for (const RaySet& set : sets) {
    fmt::print(stderr, "hlbvh_bench: {} rays ({})\n", set.name, set.rays.size());
    out.ray_sets.push_back({set.name, set.rays.size(), set.how});
    for (RayRow& r : time_set(set, tracers, settings.repeat)) out.rays.push_back(std::move(r));
  }
}

}  // namespace hlbvh::bench
