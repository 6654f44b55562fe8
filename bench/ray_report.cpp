// Markdown and JSON of the ray rows.
#include "ray_report.hpp"

#include <fmt/core.h>

#include <optional>
#include <string>

namespace hlbvh::bench {

namespace {

double mrays_per_s(const RayRow& r) { return r.ms > 0 ? static_cast<double>(r.rays) / r.ms / 1000.0 : 0.0; }

// Throughput over that of rtcIntersect1 on embree-commit-medium, same mesh and ray set.
std::optional<double> vs_reference(const MeshResult& m, const RayRow& r) {
  for (const RayRow& ref : m.rays)
    if (ref.ray_set == r.ray_set && ref.traverser == "rtcIntersect1" && ref.tree == "embree-commit-medium" &&
        ref.ms > 0 && r.ms > 0)
      return ref.ms / r.ms;
  return std::nullopt;
}

std::string or_dash(const std::optional<double>& v, const char* format) {
  return v ? fmt::format(fmt::runtime(format), *v) : std::string("—");
}

// The fraction of rays whose answer matches (1 - differing / rays).
std::optional<double> agreement(const RayRow& r, const std::optional<std::size_t>& differing) {
  if (!differing || r.rays == 0) return std::nullopt;
  return 1.0 - static_cast<double>(*differing) / static_cast<double>(r.rays);
}

// The differing rays that are not ties.
std::optional<std::size_t> beyond_ties(const RayRow& r) {
  if (!r.differing) return std::nullopt;
  return *r.differing - r.differing_ties.value_or(0);
}

// A percentage that reads "100.0000" only when every ray agrees: rounding never hides a difference.
std::string agreement_text(const RayRow& r, const std::optional<std::size_t>& differing) {
  const std::optional<double> a = agreement(r, differing);
  if (!a) return "—";
  std::string text = fmt::format("{:.4f}", 100.0 * *a);
  if (*differing > 0 && text == "100.0000") text = "99.9999";
  return text;
}


}  // namespace

void print_ray_markdown(const RunInfo& info, const std::vector<MeshResult>& meshes) {
  bool any = false;
  for (const MeshResult& m : meshes) any = any || !m.rays.empty();
  if (!any) return;
  fmt::print("\nRay throughput, closest hit: median of {} timed traces per row after 1 warm-up, rows interleaved "
             "round by round, {} threads. {}\n",
             info.repeat, info.threads,
             info.embree.empty() ? "Embree is absent: no reference, no agreement."
                                 : "Agreement: the hit primitive (or the miss) against rtcIntersect1 on "
                                   "embree-commit-medium.");
  fmt::print("\n| mesh | rays | traverser | tree | Mrays/s | × rtcIntersect1 medium | nodes/ray | tris/ray | "
             "hit % | agreement % | agreement up to ties % | differing rays (ties) |\n");
  fmt::print("|---|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|\n");
  for (const MeshResult& m : meshes) {
    for (const RayRow& r : m.rays) {
      const double hit = r.rays ? 100.0 * static_cast<double>(r.hits) / static_cast<double>(r.rays) : 0.0;
      const std::string differing =
          r.differing ? fmt::format("{} ({})", *r.differing, r.differing_ties.value_or(0)) : std::string("—");
      fmt::print("| {} | {} | {} | {} | {:.2f} | {} | {} | {} | {:.2f} | {} | {} | {} |\n", m.name, r.ray_set,
                 r.traverser, r.tree, mrays_per_s(r), or_dash(vs_reference(m, r), "{:.2f}"),
                 or_dash(r.nodes_per_ray, "{:.1f}"), or_dash(r.prims_per_ray, "{:.1f}"), hit,
                 agreement_text(r, r.differing), agreement_text(r, beyond_ties(r)), differing);
    }
  }
  fmt::print("\n");
  for (const MeshResult& m : meshes)
    for (const RaySetInfo& s : m.ray_sets) fmt::print("- {} {} rays: {}.\n", m.name, s.name, s.how);
}

nlohmann::ordered_json ray_json(const MeshResult& m) {
  using json = nlohmann::ordered_json;
  auto opt = [](const std::optional<double>& v) { return v ? json(*v) : json(nullptr); };
  auto count = [](const std::optional<std::size_t>& v) { return v ? json(*v) : json(nullptr); };
  json sets = json::array();
  for (const RaySetInfo& s : m.ray_sets) sets.push_back({{"name", s.name}, {"rays", s.rays}, {"how", s.how}});
  json rows = json::array();
  for (const RayRow& r : m.rays) {
    rows.push_back({{"ray_set", r.ray_set},
                    {"traverser", r.traverser},
                    {"tree", r.tree},
                    {"rays", r.rays},
                    {"ms", r.ms},
                    {"runs_ms", r.runs_ms},
                    {"mrays_per_s", mrays_per_s(r)},
                    {"throughput_over_embree_commit_medium", opt(vs_reference(m, r))},
                    {"nodes_per_ray", opt(r.nodes_per_ray)},
                    {"prims_per_ray", opt(r.prims_per_ray)},
                    {"hits", r.hits},
                    {"agreement_with_embree_commit_medium", opt(agreement(r, r.differing))},
                    {"differing_from_embree_commit_medium", count(r.differing)},
                    {"differing_ties", count(r.differing_ties)},
                    {"agreement_up_to_ties", opt(agreement(r, beyond_ties(r)))},
                    {"agreement_with_ours_on_hlbvh", opt(agreement(r, r.differing_from_hlbvh))},
                    {"differing_from_ours_on_hlbvh", count(r.differing_from_hlbvh)},
                    {"timed", r.timed}});
  }
  return {{"ray_sets", sets}, {"rays", rows}};
}

}  // namespace hlbvh::bench
