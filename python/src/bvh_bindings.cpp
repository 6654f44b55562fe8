// hlbvh.Bvh (a host tree with zero-copy views), hlbvh.DeviceBvh (a tree in CUDA memory),
// validate / refit / save / load.
#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>
#include <nanobind/stl/string.h>

#include <mutex>
#include <shared_mutex>
#include <string>
#include <utility>

#include "bindings.hpp"
#include "hlbvh/errors.hpp"
#include "hlbvh/file.hpp"
#include "hlbvh/refit.hpp"
#include "hlbvh/validate.hpp"

#if HLBVH_PY_HAVE_CUDA
#include <cuda_runtime_api.h>
#endif

namespace hlbvh::py {

using namespace nb::literals;

namespace {

/// A str or os.PathLike path as UTF-8; bytes paths (and anything else) are a TypeError, not the
/// std::bad_cast that casting os.fspath's bytes to a string raised.
std::string fspath(nb::handle path) {
  const nb::object p = nb::module_::import_("os").attr("fspath")(path);
  if (!nb::isinstance<nb::str>(p))
    throw nb::type_error(("path must be a str or os.PathLike of str, got " +
                          nb::cast<std::string>(path.type().attr("__qualname__")))
                             .c_str());
  std::string s = nb::cast<std::string>(p);
  if (s.find('\0') != std::string::npos) throw nb::value_error("embedded null byte in path");  // as open() says
  return s;
}

const char* kind_name(Kind k) {
  switch (k) {
    case Kind::triangles: return "triangles";
    case Kind::boxes: return "boxes";
    case Kind::file: break;
  }
  return "file";
}

nb::object maybe(const nb::object& o) { return o.is_valid() ? o : nb::none(); }

// A host copy of a device array through its framework (torch .cpu(), cupy .get()), or None.
nb::object host_copy(const nb::object& obj) {
  if (!obj.is_valid() || obj.is_none()) return nb::none();
  if (nb::hasattr(obj, "cpu")) return obj.attr("cpu")();
  if (nb::hasattr(obj, "get")) return obj.attr("get")();
  return nb::none();
}

#if HLBVH_PY_HAVE_CUDA
struct DeviceGuard {
  int previous = -1;
  explicit DeviceGuard(int device) {
    if (cudaGetDevice(&previous) != cudaSuccess) {
      (void)cudaGetLastError();
      previous = -1;
    }
    if (previous != device) (void)cudaSetDevice(device);
  }
  ~DeviceGuard() {
    if (previous >= 0) (void)cudaSetDevice(previous);
  }
};
#endif

// A device array (K, C) of uint32 as a torch tensor when torch is there, else a DLPack-capable
// nanobind array. Kept alive by `owner`.
nb::object device_view(const std::uint32_t* data, std::size_t rows, std::size_t cols, int device, nb::handle owner) {
  static std::uint32_t dummy = 0;  // never dereferenced on the device: shape is 0 then
  auto* p = const_cast<std::uint32_t*>(data ? data : &dummy);
  const bool two_d = cols > 1;
  const std::size_t shape2[2] = {rows, cols};
  const std::size_t shape1[1] = {rows};
  bool have_torch = true;
  try {
    nb::module_::import_("torch");
  } catch (const nb::python_error&) {
    have_torch = false;
  }
  if (have_torch)
    return nb::ndarray<nb::pytorch, std::uint32_t>(p, two_d ? 2 : 1, two_d ? shape2 : shape1, owner, nullptr,
                                                     nb::dtype<std::uint32_t>(), kDeviceCuda, device)
        .cast();
  return nb::ndarray<std::uint32_t>(p, two_d ? 2 : 1, two_d ? shape2 : shape1, owner, nullptr,
                                    nb::dtype<std::uint32_t>(), kDeviceCuda, device)
      .cast();
}

PyBvh* host_tree(Bvh&& bvh, Kind kind) {
  auto* t = new PyBvh;
  t->bvh = std::move(bvh);
  t->kind = kind;
  return t;
}

constexpr const char* kBvhDoc = R"doc(A bounding volume hierarchy in host memory (docs/FORMAT.md).

Made by hlbvh.build(), hlbvh.build_boxes(), hlbvh.load() or DeviceBvh.download(); not constructed
directly. It keeps a reference to the arrays it was built from (no copy when they were float32 /
uint32-compatible and C-contiguous), so the queries (ray_cast, occluded, closest_point, overlaps),
validate() and refit() need no mesh argument. Writing into those arrays in place moves the
triangles under the tree: call refit() afterwards.

Attributes:
    nodes: numpy structured array, dtype [('lo','<f4',3), ('hi','<f4',3), ('a','<u4'), ('b','<u4')],
        one 32-byte node per entry, depth-first with the root at 0. Inner node: a, b are the
        children; leaf (b & 0x80000000): prim_order[a : a + (b & 0x7fffffff)]. A read-only view
        of the tree's own memory (no copy), valid as long as any view or the Bvh lives.
    prim_order: numpy uint32 array, the input primitive of each leaf slot (read-only view).
    stats: dict of build statistics and tree shape.
)doc";

}  // namespace

PyDeviceBvh::~PyDeviceBvh() {
#if HLBVH_PY_HAVE_CUDA
  // The memory goes back on the tree's own device (a failed build holds none: no CUDA call then).
  if (bvh.nodes() != nullptr || bvh.prim_order() != nullptr) {
    DeviceGuard guard(device);
    bvh.reset();
  }
#endif
}

void check_soup(const Points& vertices, const char* name) {
  if (vertices.rows % 3 != 0)
    throw InvalidInput(std::string(name) + ": a triangle soup (faces=None) needs a multiple of 3 vertex rows, got " +
                       std::to_string(vertices.rows));
}

Backend parse_backend(const std::string& name) {
  if (name == "cpu") return Backend::cpu;
  if (name == "cuda") return Backend::cuda;
  if (name == "auto") return Backend::automatic;
  throw InvalidOption("unknown backend '" + name + "' (expected 'cpu', 'cuda' or 'auto')");
}

MeshArgs mesh_args(const PyBvh& self, nb::handle vertices, nb::handle faces, const char* what) {
  if (self.kind == Kind::boxes)
    throw InvalidInput(std::string(what) + ": this tree was built over boxes (build_boxes), not triangles");
  MeshArgs m;
  if (vertices.is_none()) {
    if (!self.vertices.valid())
      throw InvalidInput(std::string(what) +
                         ": this tree has no mesh attached (it was loaded from a file): pass vertices= (and faces=)");
    m.vertices = self.vertices;
  } else {
    m.vertices = import_points(vertices, "vertices");
  }
  if (faces.is_none()) {
    m.faces = self.faces;
  } else {
    m.faces = import_faces(faces, "faces");
  }
  if (!m.faces.valid()) check_soup(m.vertices, "vertices");
  return m;
}

BoxArgs box_args(const PyBvh& self, nb::handle lo, nb::handle hi, const char* what) {
  if (self.kind != Kind::boxes)
    throw InvalidInput(std::string(what) + ": this tree was not built over boxes");
  BoxArgs b;
  if (lo.is_none() != hi.is_none()) throw nb::type_error((std::string(what) + ": pass both lo and hi, or neither").c_str());
  if (lo.is_none()) {
    b.lo = self.lo;
    b.hi = self.hi;
  } else {
    b.lo = import_points(lo, "lo");
    b.hi = import_points(hi, "hi");
  }
  if (b.lo.rows != b.hi.rows)
    throw nb::value_error(("lo and hi must have the same number of rows, got " + std::to_string(b.lo.rows) + " and " +
                           std::to_string(b.hi.rows))
                              .c_str());
  return b;
}

nb::dict stats_dict(const BuildStats& s, const Bvh* tree, Kind kind, std::size_t input_primitives, std::size_t nodes,
                    std::size_t prims) {
  nb::dict d;
  d["builder"] = s.builder;
  d["backend"] = s.backend;
  d["build_ms"] = s.build_ms;
  nb::dict stages;
  for (const auto& [name, ms] : s.stages_ms) stages[name.c_str()] = ms;
  d["stages_ms"] = stages;
  d["primitives"] = input_primitives;
  if (kind == Kind::triangles || kind == Kind::file) d["triangles"] = input_primitives;
  if (kind == Kind::boxes) d["boxes"] = input_primitives;
  d["excluded"] = s.excluded;
  d["clusters"] = s.clusters;
  d["cluster_bits"] = s.cluster_bits;
  d["cell_stretch"] = nb::make_tuple(s.cell_stretch[0], s.cell_stretch[1], s.cell_stretch[2]);
  d["morton_collision_rate"] = s.morton_collision_rate;
  d["peak_bytes"] = s.peak_bytes;
  d["nodes"] = nodes;
  d["prims"] = prims;
  if (tree) {
    const TreeShape shape = tree_shape(*tree);
    d["leaves"] = shape.leaves;
    d["max_depth"] = shape.max_depth;
    nb::dict hist;
    for (const auto& [size, count] : shape.leaf_size_histogram) hist[nb::int_(size)] = count;
    d["leaf_size_histogram"] = hist;
  } else {
    d["leaves"] = nodes ? (nodes + 1) / 2 : 0;
    d["max_depth"] = nb::none();
    d["leaf_size_histogram"] = nb::none();
  }
  return d;
}

void register_bvh(nb::module_& m) {
  nb::class_<PyBvh> cls(m, "Bvh", kBvhDoc);
  cls.def_prop_ro(
         "nodes",
         [](const PyBvh& self) {
           nb::object owner = nb::find(&self);
           const auto* bytes = reinterpret_cast<const std::uint8_t*>(self.bvh.nodes.data());
           return numpy_view(bytes, {self.bvh.nodes.size() * sizeof(Node)}, owner).attr("view")(node_dtype());
         },
         "The nodes: a read-only numpy structured view (no copy) of dtype\n"
         "[('lo','<f4',3), ('hi','<f4',3), ('a','<u4'), ('b','<u4')] (docs/FORMAT.md).")
      .def_prop_ro(
          "prim_order",
          [](const PyBvh& self) {
            return numpy_view(self.bvh.prim_order.data(), {self.bvh.prim_order.size()}, nb::find(&self));
          },
          "Input primitive index of each leaf slot: a read-only numpy uint32 view (no copy).")
      .def_prop_ro(
          "stats",
          [](const PyBvh& self) {
            return stats_dict(self.bvh.stats, &self.bvh, self.kind, self.bvh.input_primitives, self.bvh.nodes.size(),
                              self.bvh.prim_order.size());
          },
          "Build statistics and tree shape, a new dict on every access:\n"
          "builder ('hlbvh' or 'sweep'), backend ('cpu' or 'cuda'), build_ms, stages_ms (stage -> ms, in\n"
          "order), primitives (given, valid or not; also as 'triangles' or 'boxes'), excluded (dropped for\n"
          "NaN/Inf coordinates or inverted boxes), clusters, cluster_bits (of the clusters' key),\n"
          "cell_stretch (log2 of each axis's Morton cell edge over the shortest's, a tuple),\n"
          "morton_collision_rate, peak_bytes, nodes,\n"
          "prims (len(prim_order)), leaves, max_depth, leaf_size_histogram (leaf size -> count).\n"
          "A tree from load() has no build statistics (zeros and empty strings).")
      .def_prop_ro("max_leaf_size", [](const PyBvh& self) { return self.bvh.max_leaf_size; },
                   "The leaf size bound the builder honoured.")
      .def_prop_ro("input_primitives", [](const PyBvh& self) { return self.bvh.input_primitives; },
                   "Primitives given to the build, valid or not.")
      .def_prop_ro("kind", [](const PyBvh& self) { return kind_name(self.kind); },
                   "'triangles' (build), 'boxes' (build_boxes) or 'file' (load without a mesh).")
      .def_prop_ro("vertices", [](const PyBvh& self) { return maybe(self.vertices.object); },
                   "The vertex array the queries use: the caller's own array when no conversion was needed "
                   "(else a float32 copy), or None.")
      .def_prop_ro("faces", [](const PyBvh& self) { return maybe(self.faces.object); },
                   "The face array the queries use (caller's array or a uint32 copy), or None for a soup.")
      .def_prop_ro(
          "boxes", [](const PyBvh& self) -> nb::object {
            if (!self.lo.valid()) return nb::none();
            return nb::make_tuple(self.lo.object, self.hi.object);
          },
          "(lo, hi) of a tree from build_boxes, else None.")
      .def_prop_ro(
          "_mesh_pointers",
          [](const PyBvh& self) {
            auto addr = [](const void* p) { return reinterpret_cast<std::uintptr_t>(p); };
            if (self.kind == Kind::boxes) return nb::make_tuple(addr(self.lo.data), addr(self.hi.data));
            return nb::make_tuple(addr(self.vertices.data), addr(self.faces.valid() ? self.faces.data : nullptr));
          },
          "Debug aid: the addresses the library read the primitives from, (vertices, faces) or (lo, hi).")
      .def("__len__", [](const PyBvh& self) { return self.bvh.nodes.size(); }, "Number of nodes.")
      .def("__repr__",
           [](const PyBvh& self) {
             return "<hlbvh.Bvh " + std::string(kind_name(self.kind)) + ": " + std::to_string(self.bvh.input_primitives) +
                    " primitives, " + std::to_string(self.bvh.nodes.size()) + " nodes, max_leaf_size " +
                    std::to_string(self.bvh.max_leaf_size) + ">";
           })
      .def(
          "sah_cost",
          [](const PyBvh& self) {
            nb::gil_scoped_release release;
            std::shared_lock lock(self.mutex);
            return sah_cost(self.bvh);
          },
          "SAH cost with traversal and intersection cost 1, areas relative to the root's (0 for an\n"
          "empty tree), in double precision.")
      .def(
          "validate",
          [](const PyBvh& self, nb::handle a, nb::handle b) {
            ValidationResult r;
            if (self.kind == Kind::boxes) {
              const BoxArgs boxes = box_args(self, a, b, "validate");
              nb::gil_scoped_release release;
              std::shared_lock lock(self.mutex);
              r = validate(self.bvh, boxes.view());
            } else {
              const MeshArgs mesh = mesh_args(self, a, b, "validate");
              nb::gil_scoped_release release;
              std::shared_lock lock(self.mutex);
              r = validate(self.bvh, mesh.view());
            }
            if (!r.ok) raise_validation_error(r.message);
          },
          "vertices"_a = nb::none(), "faces"_a = nb::none(),
          nb::sig("def validate(self, vertices: ArrayLike | None = None, faces: ArrayLike | None = None) -> None"),
          R"doc(Checks the output contract against the primitives; raises hlbvh.ValidationError
naming the first violation.

Checked: node indices in range, depth-first order with the root at 0, every valid primitive
exactly once in prim_order and no invalid one, leaves tiling prim_order with 1..max_leaf_size
primitives each, child boxes inside their parents, leaf boxes holding their primitives' boxes.

Args:
    vertices: (N, 3) float array; None: the tree's own vertices.
    faces: (M, 3) integer array; None: the tree's own faces (a soup when it has none).
    For a tree from build_boxes the two arguments are lo and hi (None: its own boxes).
)doc")
      .def(
          "is_valid",
          [](const PyBvh& self, nb::handle a, nb::handle b) {
            ValidationResult r;
            if (self.kind == Kind::boxes) {
              const BoxArgs boxes = box_args(self, a, b, "is_valid");
              nb::gil_scoped_release release;
              std::shared_lock lock(self.mutex);
              r = validate(self.bvh, boxes.view());
            } else {
              const MeshArgs mesh = mesh_args(self, a, b, "is_valid");
              nb::gil_scoped_release release;
              std::shared_lock lock(self.mutex);
              r = validate(self.bvh, mesh.view());
            }
            return r.ok;
          },
          "vertices"_a = nb::none(), "faces"_a = nb::none(),
          nb::sig("def is_valid(self, vertices: ArrayLike | None = None, faces: ArrayLike | None = None) -> bool"),
          "Like validate(), but returns True or False instead of raising.")
      .def(
          "save",
          [](const PyBvh& self, nb::handle path) {
            const std::string p = fspath(path);
            nb::gil_scoped_release release;
            std::shared_lock lock(self.mutex);
            save_bvh(self.bvh, p);
          },
          "path"_a, nb::sig("def save(self, path: str | os.PathLike[str]) -> None"),
          "Writes the tree in the binary format of docs/FORMAT.md (the same bytes as `hlbvh build --out`).\n"
          "Statistics and the mesh are not stored. Raises hlbvh.Error when the file cannot be written.")
      .def(
          "refit",
          [](nb::handle self_h, nb::handle a, nb::handle b) {
            PyBvh& self = nb::cast<PyBvh&>(self_h);
            if (self.kind == Kind::boxes) {
              if (a.is_none() || b.is_none()) throw nb::type_error("refit of a box tree needs lo and hi");
              BoxArgs boxes = box_args(self, a, b, "refit");
              {
                nb::gil_scoped_release release;
                std::unique_lock lock(self.mutex);
                refit_boxes(self.bvh, boxes.view());
              }
              self.lo = std::move(boxes.lo);
              self.hi = std::move(boxes.hi);
            } else {
              if (a.is_none()) throw nb::type_error("refit() needs the moved vertices");
              MeshArgs mesh = mesh_args(self, a, b, "refit");
              {
                nb::gil_scoped_release release;
                std::unique_lock lock(self.mutex);
                refit(self.bvh, mesh.view());
              }
              self.vertices = std::move(mesh.vertices);
              self.faces = std::move(mesh.faces);
              self.kind = Kind::triangles;
            }
            return nb::borrow(self_h);
          },
          "vertices"_a, "faces"_a = nb::none(),
          nb::sig("def refit(self, vertices: ArrayLike, faces: ArrayLike | None = None) -> Bvh"),
          R"doc(Recomputes every box bottom-up for moved primitives, keeping the topology; returns self.

The tree then passes validate() against the new mesh, and the queries use it: `vertices` (and
`faces` when given) replace the arrays the tree keeps. Quality degrades as the motion grows:
rebuild then. A triangle the build excluded (NaN/Inf) that the new mesh makes valid is a
ValueError, raised before anything changes: a refit cannot add it to the tree.

Args:
    vertices: (N, 3) float array, the moved vertices (same triangles).
    faces: (M, 3) integer array; None: the tree's own faces (a soup when it has none).
    For a tree from build_boxes the two arguments are the new lo and hi.

Raises:
    hlbvh.InvalidInput: another triangle count than the tree was built over (nothing changed),
        or a triangle of the tree with a NaN/Inf vertex or an index out of range, named
        (the boxes are then unspecified: refit again or rebuild).
)doc");

  register_queries(cls, m);

  m.def(
      "load",
      [](nb::handle path, nb::handle vertices, nb::handle faces) {
        const std::string p = fspath(path);
        if (vertices.is_none() && !faces.is_none())
          throw nb::type_error("load: faces given without vertices (pass both, or vertices alone for a soup)");
        Bvh bvh;
        {
          nb::gil_scoped_release release;
          bvh = load_bvh(p);
        }
        PyBvh* t = host_tree(std::move(bvh), Kind::file);
        nb::object obj = nb::cast(t, nb::rv_policy::take_ownership);
        if (!vertices.is_none()) {
          MeshArgs mesh = mesh_args(*t, vertices, faces, "load");
          ValidationResult r;
          {
            nb::gil_scoped_release release;
            r = validate(t->bvh, mesh.view());
          }
          if (!r.ok) raise_validation_error(p + " does not fit the mesh given: " + r.message);
          t->vertices = std::move(mesh.vertices);
          t->faces = std::move(mesh.faces);
          t->kind = Kind::triangles;
        }
        return obj;
      },
      "path"_a, "vertices"_a = nb::none(), "faces"_a = nb::none(),
      nb::sig("def load(path: str | os.PathLike[str], vertices: ArrayLike | None = None, "
              "faces: ArrayLike | None = None) -> Bvh"),
      R"doc(Reads a file written by Bvh.save() or `hlbvh build --out` (docs/FORMAT.md).

Args:
    path: the file.
    vertices, faces: optionally the mesh the tree was built over; it is validated against the
        tree (hlbvh.ValidationError if it does not fit) and attached for queries. Without it the
        tree's kind is 'file' and queries need vertices= (and faces=).

Raises:
    hlbvh.InvalidInput: a missing file or one that is not an hlbvh file, another version or node
        size, a wrong size (truncated, or trailing bytes), or a tree that breaks the layout of
        docs/FORMAT.md (not depth-first preorder, leaves not tiling prim_order, a primitive index
        not below input_primitives).
)doc");

  nb::class_<PyDeviceBvh>(m, "DeviceBvh", R"doc(A tree in CUDA memory, from hlbvh.build() over CUDA arrays.

nodes and prim_order are device arrays (torch CUDA tensors when torch is installed, else
DLPack-capable arrays) viewing the tree's own memory, (K, 8) and (P,) uint32, in the layout of
docs/FORMAT.md (columns 0-5 are the box floats: use .view(torch.float32)). download() copies the
tree to the host as an hlbvh.Bvh, which has the queries.
)doc")
      .def_prop_ro(
          "nodes",
          [](const PyDeviceBvh& self) {
            return device_view(reinterpret_cast<const std::uint32_t*>(self.bvh.nodes()), self.bvh.node_count(), 8,
                               self.device, nb::find(&self));
          },
          "The nodes in device memory, (K, 8) uint32 (no copy; do not write).")
      .def_prop_ro(
          "prim_order",
          [](const PyDeviceBvh& self) {
            return device_view(self.bvh.prim_order(), self.bvh.prim_count(), 1, self.device, nb::find(&self));
          },
          "The primitive order in device memory, (P,) uint32 (no copy; do not write).")
      .def_prop_ro(
          "stats",
          [](const PyDeviceBvh& self) {
            return stats_dict(self.bvh.stats(), nullptr, self.kind, self.bvh.input_primitives(),
                              self.bvh.node_count(), self.bvh.prim_count());
          },
          "Build statistics as for Bvh.stats (peak_bytes counts device memory); max_depth and\n"
          "leaf_size_histogram are None (download() for the shape).")
      .def_prop_ro("device", [](const PyDeviceBvh& self) { return self.device; }, "The CUDA device index.")
      .def_prop_ro("max_leaf_size", [](const PyDeviceBvh& self) { return self.bvh.max_leaf_size(); })
      .def_prop_ro("input_primitives", [](const PyDeviceBvh& self) { return self.bvh.input_primitives(); })
      .def_prop_ro("kind", [](const PyDeviceBvh& self) { return kind_name(self.kind); })
      .def_prop_ro("vertices", [](const PyDeviceBvh& self) { return maybe(self.vertices.object); })
      .def_prop_ro("faces", [](const PyDeviceBvh& self) { return maybe(self.faces.object); })
      .def_prop_ro(
          "_mesh_pointers",
          [](const PyDeviceBvh& self) {
            auto addr = [](const void* p) { return reinterpret_cast<std::uintptr_t>(p); };
            if (self.kind == Kind::boxes) return nb::make_tuple(addr(self.lo.data), addr(self.hi.data));
            return nb::make_tuple(addr(self.vertices.data), addr(self.faces.valid() ? self.faces.data : nullptr));
          },
          "Debug aid: the device addresses the build read, (vertices, faces) or (lo, hi).")
      .def("__len__", [](const PyDeviceBvh& self) { return self.bvh.node_count(); })
      .def("__repr__",
           [](const PyDeviceBvh& self) {
             return "<hlbvh.DeviceBvh cuda:" + std::to_string(self.device) + " " + kind_name(self.kind) + ": " +
                    std::to_string(self.bvh.input_primitives()) + " primitives, " +
                    std::to_string(self.bvh.node_count()) + " nodes>";
           })
      .def(
          "download",
          [](const PyDeviceBvh& self) {
            Bvh bvh;
            {
              nb::gil_scoped_release release;
#if HLBVH_PY_HAVE_CUDA
              DeviceGuard guard(self.device);
#endif
              bvh = self.bvh.download();
            }
            PyBvh* t = host_tree(std::move(bvh), self.kind);
            nb::object obj = nb::cast(t, nb::rv_policy::take_ownership);
            if (self.kind == Kind::boxes) {
              nb::object lo = host_copy(self.lo.object), hi = host_copy(self.hi.object);
              if (!lo.is_none() && !hi.is_none()) {
                t->lo = import_points(lo, "lo");
                t->hi = import_points(hi, "hi");
              }
            } else {
              nb::object v = host_copy(self.vertices.object);
              if (!v.is_none()) {
                t->vertices = import_points(v, "vertices");
                nb::object f = host_copy(self.faces.object);
                if (!f.is_none()) t->faces = import_faces(f, "faces");
              } else {
                t->kind = Kind::file;
              }
            }
            return obj;
          },
          nb::sig("def download(self) -> Bvh"),
          "Copies the tree to the host as an hlbvh.Bvh (same bytes), with a host copy of the mesh\n"
          "(through the array's .cpu()) attached for its queries.");
}

}  // namespace hlbvh::py
