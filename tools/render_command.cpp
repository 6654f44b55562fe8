// `hlbvh render MESH --out image.png`: build, cast one primary ray per pixel, write a PNG of
// the shading and/or the heat map of nodes visited.
#include "render_command.hpp"

#include <fmt/core.h>

#include <CLI/CLI.hpp>
#include <chrono>
#include <cmath>
#include <sstream>
#include <string>

#include "cli_checks.hpp"
#include "hlbvh/build.hpp"
#include "hlbvh/errors.hpp"
#include "hlbvh/mesh_io.hpp"
#include "mesh_file.hpp"
#include "image.hpp"
#include "renderer.hpp"

namespace hlbvh::cli {

namespace {

render::Point parse_point(const std::string& text, const char* what) {
  render::Point p{};
  std::istringstream in(text);
  char comma = 0;
  if (!(in >> p[0] >> comma >> p[1]) || comma != ',' || !(in >> comma >> p[2]) || comma != ',' ||
      !(in >> std::ws).eof() || !std::isfinite(p[0]) || !std::isfinite(p[1]) || !std::isfinite(p[2]))
    throw InvalidOption(std::string(what) + " must be three finite numbers x,y,z, got '" + text + "'");
  return p;
}

}  // namespace

CLI::App* add_render_command(CLI::App& app, RenderArgs& args) {
  CLI::App* cmd =
      app.add_subcommand("render", "Render a mesh through its BVH: shading and a heat map of nodes visited");
  cmd->add_option("MESH", args.mesh, "mesh file (PLY, OBJ, STL, glTF, ...)")->required();
  cmd->add_option("--out", args.out, "PNG file to write")->required()->check(kNonEmptyPath);
  cmd->add_option("--width", args.width, "width of one view in pixels")
      ->check(CLI::Range(1, 16384))
      ->capture_default_str();
  cmd->add_option("--height", args.height, "height in pixels")->check(CLI::Range(1, 16384))->capture_default_str();
  cmd->add_option("--view", args.view, "shaded, heat, or both side by side")
      ->check(CLI::IsMember({"shaded", "heat", "both"}))
      ->capture_default_str();
  cmd->add_option("--eye", args.eye, "camera position x,y,z (default: fitted to the scene)");
  cmd->add_option("--look", args.look, "point looked at x,y,z (default: the scene's centre)");
  cmd->add_option("--threads", args.threads, "worker threads, 0 = all cores")
      ->check(CLI::Range(0, 4096))
      ->capture_default_str();
  return cmd;
}

int run_render(const RenderArgs& args) {
  using Clock = std::chrono::steady_clock;
  render::RenderSettings s;
  s.width = args.width;
  s.height = args.height;
  s.view = args.view == "shaded" ? render::View::shaded : args.view == "heat" ? render::View::heat : render::View::both;
  if (!args.eye.empty()) s.eye = parse_point(args.eye, "--eye");
  if (!args.look.empty()) s.look = parse_point(args.look, "--look");
  s.threads = args.threads;

  const Mesh mesh = load_mesh_reporting(args.mesh);
  Options options;
  options.threads = args.threads;
  const auto t0 = Clock::now();
  const Bvh bvh = build(mesh.view(), options);
  const double build_ms = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
  const render::Rendered r = render::render(bvh, mesh.view(), s);
  render::write_png(r.image, args.out);
  const double rays = double(s.width) * s.height;
  fmt::print(
      "{}: {} triangles, build {:.1f} ms, {} x {} rays in {:.1f} ms ({:.2f} Mrays/s), "
      "max nodes visited {}; wrote {} ({} x {})\n",
      args.mesh, mesh.num_triangles(), build_ms, s.width, s.height, r.trace_ms,
      r.trace_ms > 0 ? rays / r.trace_ms / 1e3 : 0.0, r.max_visits, args.out, r.image.width(), r.image.height());
  return 0;
}

}  // namespace hlbvh::cli
