// `hlbvh render`: its arguments and entry point.
#pragma once

#include <string>

namespace CLI {
class App;
}

namespace hlbvh::cli {

struct RenderArgs {
  std::string mesh;
  std::string out;
  int width = 640, height = 360;
  std::string view = "both";
  std::string eye, look;  // "x,y,z"; empty: fitted to the scene
  int threads = 0;
};

CLI::App* add_render_command(CLI::App& app, RenderArgs& args);
int run_render(const RenderArgs& args);

}  // namespace hlbvh::cli
