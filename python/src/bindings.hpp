// The Python-side objects of the bindings and the registration entry of each binding file.
#pragma once

#include <nanobind/nanobind.h>

#include <cstdint>
#include <shared_mutex>
#include <string>

#include "array_views.hpp"
#include "hlbvh/bvh.hpp"
#include "hlbvh/cuda.hpp"
#include "hlbvh/input.hpp"
#include "hlbvh/options.hpp"

namespace hlbvh::py {

namespace nb = nanobind;

/// What a tree was built over, hence what its queries and validate() take.
enum class Kind { triangles, boxes, file };

/// A host tree plus the arrays it was built from (kept alive, not copied), so queries need no
/// mesh argument. Queries take `mutex` shared, refit takes it exclusively (both without the GIL).
struct PyBvh {
  Bvh bvh;
  Kind kind = Kind::file;
  Points vertices;  // triangles: the vertices (a soup when `faces` is not valid)
  Faces faces;
  Points lo, hi;  // boxes
  mutable std::shared_mutex mutex;
};

/// A tree in CUDA memory (build from CUDA arrays) and the device arrays it was built from.
struct PyDeviceBvh {
  cuda::DeviceBvh bvh;
  int device = 0;
  Kind kind = Kind::triangles;
  Points vertices;
  Faces faces;
  Points lo, hi;
  ~PyDeviceBvh();
};

/// The triangles a call works on: the given arrays, or the tree's own ones when `vertices` is
/// None; `faces` None means the tree's faces (a soup if it has none). Keeps the arrays alive.
struct MeshArgs {
  Points vertices;
  Faces faces;
  [[nodiscard]] TriangleMeshView view() const {
    return {vertices.data, vertices.rows, faces.valid() ? faces.data : nullptr, faces.valid() ? faces.rows : 0};
  }
};
MeshArgs mesh_args(const PyBvh& self, nb::handle vertices, nb::handle faces, const char* what);

/// Boxes as (lo, hi) for a tree over boxes: the given arrays or the tree's own ones.
struct BoxArgs {
  Points lo, hi;
  [[nodiscard]] BoxesView view() const { return {lo.data, hi.data, lo.rows}; }
};
BoxArgs box_args(const PyBvh& self, nb::handle lo, nb::handle hi, const char* what);

/// Checks a triangle soup's vertex count (a multiple of 3).
void check_soup(const Points& vertices, const char* name);

/// "cpu", "cuda", "auto" -> Backend; anything else is InvalidOption.
Backend parse_backend(const std::string& name);

/// Statistics of a build and the tree's shape as a dict.
nb::dict stats_dict(const BuildStats& stats, const Bvh* tree, Kind kind, std::size_t input_primitives,
                    std::size_t nodes, std::size_t prims);

/// Raises hlbvh.ValidationError with `message`.
[[noreturn]] void raise_validation_error(const std::string& message);

void register_errors(nb::module_& m);
void register_bvh(nb::module_& m);
void register_build(nb::module_& m);
/// Query methods of Bvh (called by register_bvh).
void register_queries(nb::class_<PyBvh>& cls, nb::module_& m);

}  // namespace hlbvh::py
