// hlbvh command-line tool: parses the command line and turns every failure into one line on
// stderr and an exit code (2 for usage errors, 1 for the rest).
#include <CLI/CLI.hpp>
#include <fmt/core.h>

#include <cstdio>
#include <exception>
#include <new>
#include <string>

#include "commands.hpp"
#include "hlbvh/errors.hpp"
#include "render_command.hpp"

namespace {

int fail(std::string message, int code) {
  // One line per error, whatever the message holds.
  for (char& c : message) {
    if (c == '\n' || c == '\r') c = ' ';
  }
  fmt::print(stderr, "hlbvh: error: {}\n", message);
  return code;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Builds bounding volume hierarchies over triangle meshes.", "hlbvh"};
  app.set_version_flag("--version", std::string("hlbvh ") + HLBVH_VERSION);
  app.require_subcommand(1);
  hlbvh::cli::BuildArgs build_args;
  hlbvh::cli::ValidateArgs validate_args;
  CLI::App* build = hlbvh::cli::add_build_command(app, build_args);
  hlbvh::cli::add_validate_command(app, validate_args);
  hlbvh::cli::RenderArgs render_args;
  CLI::App* render = hlbvh::cli::add_render_command(app, render_args);

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    if (e.get_exit_code() == 0) return app.exit(e);  // --help, --version
    std::string message = e.what();
    if (message.rfind(": ", 0) == 0) message.erase(0, 2);  // a hidden option's empty name
    return fail(message + " (see 'hlbvh --help')", 2);
  }

  try {
    if (build->parsed()) return hlbvh::cli::run_build(build_args);
    if (render->parsed()) return hlbvh::cli::run_render(render_args);
    return hlbvh::cli::run_validate(validate_args);
  } catch (const hlbvh::InvalidOption& e) {
    return fail(e.what(), 2);
  } catch (const std::bad_alloc&) {
    return fail("out of memory", 1);
  } catch (const std::exception& e) {
    return fail(e.what(), 1);
  } catch (...) {
    return fail("unknown failure", 1);
  }
}
