// Printing a build report: a table for people, a JSON object for scripts.
#include "report.hpp"

#include <fmt/core.h>

#include <nlohmann/json.hpp>
#include <string>

namespace hlbvh::cli {

namespace {

double mtris_per_s(const BuildReport& r) {
  return r.stats.build_ms > 0 ? static_cast<double>(r.triangles) / r.stats.build_ms / 1000.0 : 0.0;
}

double bytes_per_triangle(const BuildReport& r) {
  return r.triangles > 0 ? static_cast<double>(r.stats.peak_bytes) / r.triangles : 0.0;
}

// 1234567 -> "1,234,567": the counts here run into the millions.
std::string grouped(std::size_t v) {
  std::string digits = std::to_string(v);
  std::string out;
  for (std::size_t i = 0; i < digits.size(); ++i) {
    if (i > 0 && (digits.size() - i) % 3 == 0) out += ',';
    out += digits[i];
  }
  return out;
}

const char* backend_name(Backend b) {
  switch (b) {
    case Backend::cpu: return "cpu";
    case Backend::cuda: return "cuda";
    case Backend::automatic: return "auto";
  }
  return "?";
}

void row(const std::string& name, const std::string& value) {
  fmt::print("{:<22}{}\n", name, value);
}

}  // namespace

void print_table(const BuildReport& r) {
  const BuildStats& s = r.stats;
  row("mesh", r.mesh);
  row("triangles", grouped(r.triangles));
  row("excluded", grouped(s.excluded));
  row("builder", fmt::format("{} ({}, {} threads, preset {})", s.builder, s.backend, r.threads,
                             r.preset));
  row("options", fmt::format("morton_bits={} cluster_bits={} extra_cluster_bits={} size_bits={} fit_cells={} sah_bins={} bottom_merge_size={} max_leaf_size={}",
                             r.options.morton_bits, r.options.cluster_bits, r.options.extra_cluster_bits, r.options.size_bits,
                             r.options.fit_cells ? "on" : "off", r.options.sah_bins, r.options.bottom_merge_size, r.options.max_leaf_size));
  row("runs", fmt::format("{} timed after 1 warm-up; median shown", r.repeat));
  row("load ms (not timed)", fmt::format("{:.2f}", r.load_ms));
  for (const auto& [stage, ms] : s.stages_ms) row("  " + stage + " ms", fmt::format("{:.3f}", ms));
  row("build ms", fmt::format("{:.3f}", s.build_ms));
  row("Mtris/s", fmt::format("{:.2f}", mtris_per_s(r)));
  row("SAH cost", fmt::format("{:.4f}", r.sah_cost));
  row("nodes", grouped(r.shape.nodes));
  row("leaves", grouped(r.shape.leaves));
  row("max depth", std::to_string(r.shape.max_depth));
  std::string hist;
  for (const auto& [size, count] : r.shape.leaf_size_histogram) {
    hist += fmt::format("{}{}:{}", hist.empty() ? "" : " ", size, count);
  }
  row("leaf sizes (size:n)", hist.empty() ? "-" : hist);
  row("clusters", fmt::format("{} ({} bits)", grouped(s.clusters), s.cluster_bits));
  row("cell stretch (log2)", fmt::format("{} {} {} (x y z)", s.cell_stretch[0], s.cell_stretch[1], s.cell_stretch[2]));
  row("Morton collisions", fmt::format("{:.3f}%", 100.0 * s.morton_collision_rate));
  row("peak bytes", fmt::format("{} ({:.1f} B/triangle)", grouped(s.peak_bytes),
                                bytes_per_triangle(r)));
  if (!r.out.empty()) row("saved to", r.out);
}

void print_json(const BuildReport& r) {
  const BuildStats& s = r.stats;
  nlohmann::ordered_json j;
  j["mesh"] = r.mesh;
  j["triangles"] = r.triangles;
  j["excluded"] = s.excluded;
  j["builder"] = s.builder;
  j["backend"] = s.backend;
  j["preset"] = r.preset;
  j["options"] = {{"morton_bits", r.options.morton_bits},
                  {"cluster_bits", r.options.cluster_bits},
                  {"extra_cluster_bits", r.options.extra_cluster_bits},
                  {"size_bits", r.options.size_bits},
                  {"fit_cells", r.options.fit_cells},
                  {"sah_bins", r.options.sah_bins},
                  {"bottom_merge_size", r.options.bottom_merge_size},
                  {"max_leaf_size", r.options.max_leaf_size},
                  {"backend", backend_name(r.options.backend)}};
  j["threads"] = r.threads;
  j["repeat"] = r.repeat;
  j["load_ms"] = r.load_ms;
  j["build_ms"] = s.build_ms;
  nlohmann::ordered_json stages = nlohmann::ordered_json::object();
  for (const auto& [stage, ms] : s.stages_ms) stages[stage] = ms;
  j["stages_ms"] = stages;
  j["mtris_per_s"] = mtris_per_s(r);
  j["sah_cost"] = r.sah_cost;
  j["nodes"] = r.shape.nodes;
  j["leaves"] = r.shape.leaves;
  j["max_depth"] = r.shape.max_depth;
  nlohmann::ordered_json hist = nlohmann::ordered_json::object();
  for (const auto& [size, count] : r.shape.leaf_size_histogram) hist[std::to_string(size)] = count;
  j["leaf_size_histogram"] = hist;
  j["clusters"] = s.clusters;
  j["cluster_bits"] = s.cluster_bits;
  j["cell_stretch"] = {s.cell_stretch[0], s.cell_stretch[1], s.cell_stretch[2]};
  j["morton_collision_rate"] = s.morton_collision_rate;
  j["peak_bytes"] = s.peak_bytes;
  j["peak_bytes_per_triangle"] = bytes_per_triangle(r);
  j["out"] = r.out.empty() ? nlohmann::ordered_json(nullptr) : nlohmann::ordered_json(r.out);
  fmt::print("{}\n", j.dump(2));
}

}  // namespace hlbvh::cli
