// `hlbvh validate FILE MESH`: check a saved BVH against the mesh it claims to be built from.
#include <CLI/CLI.hpp>
#include <fmt/core.h>

#include <string>

#include "commands.hpp"
#include "hlbvh/file.hpp"
#include "hlbvh/mesh_io.hpp"
#include "mesh_file.hpp"
#include "hlbvh/validate.hpp"

namespace hlbvh::cli {

CLI::App* add_validate_command(CLI::App& app, ValidateArgs& args) {
  CLI::App* cmd = app.add_subcommand("validate", "Check a saved BVH against its mesh");
  cmd->add_option("FILE", args.bvh_file, "BVH file written by 'hlbvh build --out'")->required();
  cmd->add_option("MESH", args.mesh, "the mesh file the BVH was built from")->required();
  return cmd;
}

int run_validate(const ValidateArgs& args) {
  const Bvh bvh = load_bvh(args.bvh_file);
  const Mesh mesh = load_mesh_reporting(args.mesh);
  // The header records the input size; a mismatch means another mesh, whatever the tree holds.
  if (bvh.input_primitives != mesh.num_triangles()) {
    fmt::print("invalid: the BVH was built over {} primitives, the mesh has {} triangles\n",
               bvh.input_primitives, mesh.num_triangles());
    return 1;
  }
  const ValidationResult result = validate(bvh, mesh.view());
  if (!result) {
    fmt::print("invalid: {}\n", result.message);
    return 1;
  }
  fmt::print("valid\n");
  return 0;
}

}  // namespace hlbvh::cli
