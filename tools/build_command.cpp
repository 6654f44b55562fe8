// `hlbvh build`: load a mesh, build it 1 + repeat times, report the median run, maybe save it.
#include <CLI/CLI.hpp>
#include <oneapi/tbb/info.h>

#include <algorithm>
#include <chrono>
#include <cstddef>
#include <cstdint>
#include <numeric>
#include <string>
#include <vector>

#include "cli_checks.hpp"
#include "commands.hpp"
#include "hlbvh/build.hpp"
#include "hlbvh/errors.hpp"
#include "hlbvh/file.hpp"
#include "hlbvh/mesh_io.hpp"
#include "mesh_file.hpp"
#include "report.hpp"

namespace hlbvh::cli {

namespace {

// The lower middle for an even count, so the median is always a value that was measured.
double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v[(v.size() - 1) / 2];
}

// The run with the median build time, each of its stages replaced by that stage's median
// over all runs (a stage missing from a run is left out of that stage's median).
BuildStats median_stats(const std::vector<BuildStats>& runs) {
  std::vector<std::size_t> order(runs.size());
  std::iota(order.begin(), order.end(), std::size_t{0});
  std::sort(order.begin(), order.end(),
            [&](std::size_t x, std::size_t y) { return runs[x].build_ms < runs[y].build_ms; });
  BuildStats result = runs[order[(order.size() - 1) / 2]];
  for (auto& [stage, ms] : result.stages_ms) {
    std::vector<double> times;
    for (const BuildStats& run : runs) {
      for (const auto& [name, t] : run.stages_ms) {
        if (name == stage) {
          times.push_back(t);
          break;
        }
      }
    }
    ms = median(std::move(times));
  }
  return result;
}

Backend parse_backend(const std::string& name) {
  if (name == "cuda") return Backend::cuda;
  if (name == "auto") return Backend::automatic;
  return Backend::cpu;
}

// --tile N (hidden, for benchmarks): the mesh replicated N times on a grid before the build, so
// a small shipped mesh stands in for a GPU-sized scene. Kept here, not in BuildArgs: a test aid.
int tile_copies = 1;

Mesh tile_mesh(const Mesh& m, int copies) {
  float lo[3] = {0, 0, 0}, hi[3] = {0, 0, 0};
  for (std::size_t v = 0; v < m.num_vertices(); ++v) {
    for (int k = 0; k < 3; ++k) {
      const float x = m.vertices[3 * v + k];
      lo[k] = v == 0 ? x : std::min(lo[k], x);
      hi[k] = v == 0 ? x : std::max(hi[k], x);
    }
  }
  const float largest = std::max({hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2], 1e-6f});
  int per_axis = 1;
  while (per_axis * per_axis * per_axis < copies) ++per_axis;
  if (static_cast<double>(m.num_vertices()) * copies >= 4294967295.0)
    throw InvalidOption("--tile " + std::to_string(copies) + ": too many vertices");
  Mesh out;
  out.vertices.reserve(m.vertices.size() * static_cast<std::size_t>(copies));
  out.indices.reserve(m.indices.size() * static_cast<std::size_t>(copies));
  for (int c = 0; c < copies; ++c) {
    const int cell[3] = {c % per_axis, (c / per_axis) % per_axis, c / (per_axis * per_axis)};
    float offset[3];
    for (int k = 0; k < 3; ++k) {
      const float extent = hi[k] - lo[k] > 0 ? hi[k] - lo[k] : largest;
      offset[k] = static_cast<float>(cell[k]) * extent * 1.25f;
    }
    for (std::size_t v = 0; v < m.num_vertices(); ++v) {
      for (int k = 0; k < 3; ++k) out.vertices.push_back(m.vertices[3 * v + k] + offset[k]);
    }
    const auto base = static_cast<std::uint32_t>(static_cast<std::size_t>(c) * m.num_vertices());
    for (const std::uint32_t i : m.indices) out.indices.push_back(base + i);
  }
  return out;
}

Options options_from(const BuildArgs& args) {
  Options o = preset_options(parse_preset(args.preset));
  if (args.threads) o.threads = *args.threads;
  if (args.max_leaf_size) o.max_leaf_size = *args.max_leaf_size;
  if (args.cluster_bits) o.cluster_bits = *args.cluster_bits;
  if (args.extra_cluster_bits) o.extra_cluster_bits = *args.extra_cluster_bits;
  if (args.size_bits) o.size_bits = *args.size_bits;
  if (args.morton_bits) o.morton_bits = *args.morton_bits;
  if (args.sah_bins) o.sah_bins = *args.sah_bins;
  if (args.bottom_merge_size) o.bottom_merge_size = *args.bottom_merge_size;
  if (args.cubic_cells) o.fit_cells = false;
  o.backend = parse_backend(args.backend);
  return o;
}

}  // namespace

CLI::App* add_build_command(CLI::App& app, BuildArgs& args) {
  CLI::App* cmd = app.add_subcommand("build", "Build a BVH over a mesh file and report its stats");
  cmd->add_option("MESH", args.mesh, "mesh file (PLY, OBJ, STL, glTF, ...)")->required();
  cmd->add_option("--out", args.out, "save the BVH to this file (docs/FORMAT.md)")->check(kNonEmptyPath);
  cmd->add_flag("--json", args.json, "print one JSON object instead of the table");
  cmd->add_option("--builder", args.builder, "hlbvh, or sweep (the full-sweep SAH reference)")
      ->check(CLI::IsMember({"hlbvh", "sweep"}))
      ->capture_default_str();
  cmd->add_option("--backend", args.backend, "cpu, cuda or auto (hlbvh builder only)")
      ->check(CLI::IsMember({"cpu", "cuda", "auto"}))
      ->capture_default_str();
  cmd->add_option("--preset", args.preset, "fast, balanced or quality; the flags below override it")
      ->check(CLI::IsMember({"fast", "balanced", "quality"}))
      ->capture_default_str();
  cmd->add_option("--repeat", args.repeat, "timed builds after one warm-up; the median is shown")
      ->check(CLI::Range(1, 1000000))
      ->capture_default_str();
  // Range checks of these are left to hlbvh::check_options, the one place that knows them.
  auto set = [](std::optional<int>& field) { return [&field](int v) { field = v; }; };
  cmd->add_option_function<int>("--threads", set(args.threads), "worker threads, 0 = all cores");
  cmd->add_option_function<int>("--max-leaf-size", set(args.max_leaf_size),
                                "largest leaf, 1 to 1024");
  cmd->add_option_function<int>("--cluster-bits", set(args.cluster_bits),
                                "top Morton bits that define a cluster");
  cmd->add_option_function<int>("--extra-cluster-bits", set(args.extra_cluster_bits),
                                "up to this many more cluster bits while clusters average over 24 primitives, 0 to 4");
  cmd->add_option_function<int>("--size-bits", set(args.size_bits),
                                "size-class bits after the cluster bits, 0 to 3 (0: plain Morton codes)");
  cmd->add_option_function<int>("--morton-bits", set(args.morton_bits), "30 or 63");
  cmd->add_option_function<int>("--sah-bins", set(args.sah_bins), "SAH bins per axis, 2 to 64");
  cmd->add_option_function<int>("--bottom-merge-size", set(args.bottom_merge_size),
                                "bottom ranges of 2 to this many primitives built by merging (0 off, at most 32)");
  cmd->add_flag("--cubic-cells", args.cubic_cells,
                "cubic Morton cells on every axis (no stretch along an axis where the primitives are long)");
  // Hidden (a benchmark aid). CLI11 leaves a hidden option's name out of its errors, so the range
  // check's message names it.
  cmd->add_option("--tile", tile_copies, "replicate the mesh N times on a grid before building")
      ->check(CLI::Validator(
          [range = CLI::Range(1, 1000000)](std::string& v) {
            return range(v).empty() ? std::string() : "--tile must be a count from 1 to 1000000, got '" + v + "'";
          },
          "N"))
      ->group("");
  return cmd;
}

int run_build(const BuildArgs& args) {
  using Clock = std::chrono::steady_clock;
  const Options options = options_from(args);
  check_options(options);  // before the load, which can take seconds

  const auto t0 = Clock::now();
  Mesh mesh = load_mesh_reporting(args.mesh);
  if (tile_copies > 1) mesh = tile_mesh(mesh, tile_copies);
  const double load_ms = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();

  const bool sweep = args.builder == "sweep";
  auto build_once = [&] {
    return sweep ? build_sweep(mesh.view(), options) : build(mesh.view(), options);
  };

  Bvh bvh = build_once();  // warm-up: page faults, thread pool start, caches
  std::vector<BuildStats> runs;
  runs.reserve(static_cast<std::size_t>(args.repeat));
  for (int i = 0; i < args.repeat; ++i) {
    bvh = Bvh{};  // free the previous tree first, so runs do not pay for two trees at once
    bvh = build_once();
    runs.push_back(bvh.stats);
  }

  BuildReport report;
  report.mesh = args.mesh;
  report.triangles = mesh.num_triangles();
  report.load_ms = load_ms;
  report.preset = args.preset;
  report.options = options;
  // The sweep reference is serial whatever --threads says.
  report.threads = sweep                 ? 1
                   : options.threads > 0 ? options.threads
                                         : tbb::info::default_concurrency();
  report.repeat = args.repeat;
  report.stats = median_stats(runs);
  if (report.stats.builder.empty()) report.stats.builder = args.builder;
  if (report.stats.backend.empty()) report.stats.backend = "cpu";
  // The builders are deterministic, so the last tree stands for every run.
  report.sah_cost = sah_cost(bvh);
  report.shape = tree_shape(bvh);
  if (!args.out.empty()) {
    save_bvh(bvh, args.out);
    report.out = args.out;
  }

  if (args.json) {
    print_json(report);
  } else {
    print_table(report);
  }
  return 0;
}

}  // namespace hlbvh::cli
