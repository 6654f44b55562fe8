// hlbvh.build / build_boxes / preset_options: arrays in, hlbvh.Bvh (host) or hlbvh.DeviceBvh
// (CUDA arrays) out.
#include <nanobind/nanobind.h>
#include <nanobind/stl/string.h>

#include <climits>
#include <cstdint>
#include <string>
#include <utility>

#include "bindings.hpp"
#include "hlbvh/build.hpp"
#include "hlbvh/cuda.hpp"
#include "hlbvh/errors.hpp"

#if HLBVH_PY_HAVE_CUDA
#include <cuda_runtime_api.h>
#endif

namespace hlbvh::py {

using namespace nb::literals;

namespace {

constexpr const char* kOptionNames =
    "morton_bits, cluster_bits, extra_cluster_bits, size_bits, fit_cells, sah_bins, bottom_merge_size, max_leaf_size, traversal_cost, intersection_cost, "
    "threads";

bool is_number(nb::handle v) { return !nb::isinstance<nb::bool_>(v) && (nb::isinstance<nb::int_>(v) || nb::isinstance<nb::float_>(v)); }

bool bool_option(const std::string& key, nb::handle v) {
  if (!nb::isinstance<nb::bool_>(v))
    throw nb::type_error(("option " + key + " must be a bool, got " + nb::cast<std::string>(v.type().attr("__qualname__"))).c_str());
  return nb::cast<bool>(v);
}

/// An integer option: a Python int or any integer type with __index__ (numpy's), not a bool.
int int_option(const std::string& key, nb::handle v) {
  auto type_error = [&] {
    return nb::type_error(("option " + key + " must be an int, got " + nb::cast<std::string>(v.type().attr("__qualname__"))).c_str());
  };
  if (nb::isinstance<nb::bool_>(v)) throw type_error();
  nb::object as_int = nb::borrow(v);
  if (!nb::isinstance<nb::int_>(v)) {
    PyObject* index = PyNumber_Index(v.ptr());  // numpy.int64 and friends; floats and numpy.bool_ refuse
    if (index == nullptr) {
      PyErr_Clear();
      throw type_error();
    }
    as_int = nb::steal(index);
  }
  long long x = 0;
  if (!nb::try_cast(as_int, x) || x < INT_MIN || x > INT_MAX)
    throw InvalidOption(key + " is out of range, got " + std::string(nb::str(v).c_str()));
  return static_cast<int>(x);
}

float float_option(const std::string& key, nb::handle v) {
  if (!is_number(v))
    throw nb::type_error(("option " + key + " must be a number, got " + nb::cast<std::string>(v.type().attr("__qualname__"))).c_str());
  return static_cast<float>(nb::cast<double>(v));
}

Options parse_options(const char* function, const std::string& preset, const nb::kwargs& kwargs) {
  Options o = preset_options(parse_preset(preset));
  for (auto [k, v] : kwargs) {
    const std::string key = nb::cast<std::string>(k);
    if (key == "morton_bits") o.morton_bits = int_option(key, v);
    else if (key == "cluster_bits") o.cluster_bits = int_option(key, v);
    else if (key == "extra_cluster_bits") o.extra_cluster_bits = int_option(key, v);
    else if (key == "size_bits") o.size_bits = int_option(key, v);
    else if (key == "fit_cells") o.fit_cells = bool_option(key, v);
    else if (key == "sah_bins") o.sah_bins = int_option(key, v);
    else if (key == "bottom_merge_size") o.bottom_merge_size = int_option(key, v);
    else if (key == "max_leaf_size") o.max_leaf_size = int_option(key, v);
    else if (key == "threads") o.threads = int_option(key, v);
    else if (key == "traversal_cost") o.traversal_cost = float_option(key, v);
    else if (key == "intersection_cost") o.intersection_cost = float_option(key, v);
    else
      throw nb::type_error((std::string(function) + "() got an unexpected option '" + key + "' (options: " +
                            kOptionNames + ")")
                               .c_str());
  }
  check_options(o);
  return o;
}

template <class A, class B>
void check_same_place(const A& a, const B& b, const char* na, const char* nb_) {
  if (a.device_type != b.device_type || a.device_id != b.device_id)
    throw nb::value_error((std::string(na) + " and " + nb_ + " must be in the same memory (both host or both on "
                           "one CUDA device)")
                              .c_str());
}

// The torch stream the caller's work is queued on, so the build runs after it (nullptr: the
// legacy default stream).
void* caller_stream(const nb::object& array, int device) {
  try {
    nb::module_ torch = nb::module_::import_("torch");
    if (!nb::isinstance(array, torch.attr("Tensor"))) return nullptr;
    const auto s = nb::cast<std::uintptr_t>(torch.attr("cuda").attr("current_stream")(device).attr("cuda_stream"));
    return reinterpret_cast<void*>(s);
  } catch (const nb::python_error&) {
    return nullptr;
  }
}

template <class View>
cuda::DeviceBvh build_on_device(const View& view, const Options& options, int device, void* stream) {
#if HLBVH_PY_HAVE_CUDA
  nb::gil_scoped_release release;
  int previous = -1;
  if (cudaGetDevice(&previous) != cudaSuccess) {
    (void)cudaGetLastError();
    previous = -1;
  }
  if (previous != device) (void)cudaSetDevice(device);
  struct Restore {
    int previous, device;
    ~Restore() {
      if (previous >= 0 && previous != device) (void)cudaSetDevice(previous);
    }
  } restore{previous, device};
  cuda::DeviceContext context;
  context.stream = stream;
  return cuda::build_device(view, options, context);
#else
  (void)view, (void)options, (void)device, (void)stream;
  throw InvalidOption(
      "the arrays are in CUDA memory, but this hlbvh module was built without the CUDA backend "
      "(reinstall it with HLBVH_PIP_CUDA=1 pip install .), or pass host arrays");
#endif
}

void check_device_backend(const std::string& backend, const std::string& builder) {
  if (backend == "cpu")
    throw nb::value_error("the arrays are in CUDA memory but backend='cpu': pass host arrays (e.g. .cpu()) or "
                          "backend='cuda' / 'auto'");
  if (builder != "hlbvh") throw nb::value_error("builder='sweep' runs on the host only: pass host arrays");
}

Bvh host_build(const TriangleMeshView& view, const Options& o, const std::string& builder) {
  nb::gil_scoped_release release;
  return builder == "sweep" ? build_sweep(view, o) : build(view, o);
}

Bvh host_build_boxes(const BoxesView& view, const Options& o, const std::string& builder) {
  nb::gil_scoped_release release;
  return builder == "sweep" ? build_sweep_boxes(view, o) : build_boxes(view, o);
}

void check_builder(const std::string& builder) {
  if (builder != "hlbvh" && builder != "sweep")
    throw InvalidOption("unknown builder '" + builder + "' (expected 'hlbvh' or 'sweep')");
}

constexpr const char* kBuildDoc = R"doc(Builds the HLBVH over a triangle mesh.

Args:
    vertices: (N, 3) float32 or float64 array: a numpy array, a torch tensor (CPU or CUDA), or
        anything with DLPack or the buffer protocol (nested lists go through numpy). float32
        C-contiguous arrays are used in place, without a copy; others are converted once to
        float32 (float64 rounds to nearest).
    faces: (M, 3) integer array of vertex indices (int32, int64, uint32, ...), or None for a
        triangle soup, where triangle i is vertices[3i], vertices[3i+1], vertices[3i+2]. uint32
        and int32 C-contiguous arrays are used in place (int32 after checking that no index is
        negative); other integer dtypes are checked and converted once.
    backend: 'auto' (a CUDA GPU when this module has the CUDA backend and one is present, else
        the CPU), 'cpu' or 'cuda'. Host arrays with 'cuda' are copied to the GPU, built there and
        the tree copied back (same bytes as the CPU). CUDA arrays (torch CUDA tensors) are built
        on their GPU without a copy and give an hlbvh.DeviceBvh that stays in GPU memory.
    preset: 'fast', 'balanced' (the defaults) or 'quality'; the options below override it.
    builder: 'hlbvh', or 'sweep' (a serial full-sweep SAH builder, the quality yardstick; host
        only).
    **options: morton_bits (63 or 30, default 63), cluster_bits (0..morton_bits, default 20),
        extra_cluster_bits (0..4, default 2; more while clusters average over 24 primitives), size_bits
        (0..3, default 0; size-class bits after the cluster bits), fit_cells (True; Morton cells
        stretched along an axis where the primitives are long, stats['cell_stretch']), sah_bins
        (2..64, 16), bottom_merge_size (0 = off or 2..32, 0; bottom ranges that small are built by
        merging nearest neighbours), max_leaf_size (1..1024, 8), traversal_cost (1.0),
        intersection_cost (1.0), threads (0 = all cores). An unknown name is a TypeError.

Returns:
    hlbvh.Bvh (host arrays), which keeps a reference to vertices and faces for its queries, or
    hlbvh.DeviceBvh (CUDA arrays).

Triangles with a NaN or infinite vertex are excluded (not an error): they are counted in
bvh.stats['excluded'] and do not appear in prim_order. Degenerate triangles are kept. No valid
triangle gives an empty tree (0 nodes).

Raises:
    TypeError: an argument that is not an array, a wrong dtype, an unknown option.
    ValueError: a wrong shape; hlbvh.InvalidInput (a ValueError) for a negative face index (naming
        the row, e.g. "faces[7] = (0, -1, 2): negative vertex index").
    hlbvh.InvalidInput (a ValueError): a vertex index out of range, naming the triangle.
    hlbvh.InvalidOption (a ValueError): an option value that cannot be honoured, or the CUDA
        backend where it is not available.
    hlbvh.OutOfMemory (a MemoryError): an allocation of the build failed.
)doc";

constexpr const char* kBuildBoxesDoc = R"doc(Builds the HLBVH over axis-aligned boxes.

Args:
    lo, hi: (N, 3) float32 / float64 arrays of box minima and maxima (host or CUDA, as for
        build's vertices; float32 C-contiguous arrays are used without a copy).
    backend, preset, builder, **options: as for hlbvh.build().

Boxes with a NaN/Inf coordinate or lo > hi on an axis are excluded and counted in
stats['excluded']. The tree keeps lo and hi for validate(), refit() and overlaps().
)doc";

}  // namespace

void register_build(nb::module_& m) {
  m.def(
      "build",
      [](nb::handle vertices, nb::handle faces, const std::string& backend, const std::string& preset,
         const std::string& builder, const nb::kwargs& kwargs) -> nb::object {
        check_builder(builder);
        const Backend be = parse_backend(backend);
        Options o = parse_options("build", preset, kwargs);
        Points v = import_points(vertices, "vertices", Where::host_or_cuda);
        Faces f;
        if (!faces.is_none()) {
          f = import_faces(faces, "faces", Where::host_or_cuda);
          check_same_place(v, f, "vertices", "faces");
        } else {
          check_soup(v, "vertices");
        }
        const TriangleMeshView view{v.data, v.rows, f.valid() ? f.data : nullptr, f.valid() ? f.rows : 0};
        if (v.on_cuda()) {
          check_device_backend(backend, builder);
          auto* t = new PyDeviceBvh;
          nb::object obj = nb::cast(t, nb::rv_policy::take_ownership);
          t->device = v.device_id;
          t->bvh = build_on_device(view, o, v.device_id, caller_stream(v.object, v.device_id));
          t->kind = Kind::triangles;
          t->vertices = std::move(v);
          t->faces = std::move(f);
          return obj;
        }
        o.backend = be;
        Bvh bvh = host_build(view, o, builder);
        auto* t = new PyBvh;
        nb::object obj = nb::cast(t, nb::rv_policy::take_ownership);
        t->bvh = std::move(bvh);
        t->kind = Kind::triangles;
        t->vertices = std::move(v);
        t->faces = std::move(f);
        return obj;
      },
      "vertices"_a, "faces"_a = nb::none(), nb::kw_only(), "backend"_a = "auto", "preset"_a = "balanced",
      "builder"_a = "hlbvh", "options"_a,
      nb::sig("def build(vertices: ArrayLike, faces: ArrayLike | None = None, *, backend: str = 'auto', "
              "preset: str = 'balanced', builder: str = 'hlbvh', **options: int | float) -> Bvh | DeviceBvh"),
      kBuildDoc);

  m.def(
      "build_boxes",
      [](nb::handle lo, nb::handle hi, const std::string& backend, const std::string& preset,
         const std::string& builder, const nb::kwargs& kwargs) -> nb::object {
        check_builder(builder);
        const Backend be = parse_backend(backend);
        Options o = parse_options("build_boxes", preset, kwargs);
        Points l = import_points(lo, "lo", Where::host_or_cuda);
        Points h = import_points(hi, "hi", Where::host_or_cuda);
        check_same_place(l, h, "lo", "hi");
        if (l.rows != h.rows)
          throw nb::value_error(("lo and hi must have the same number of rows, got " + std::to_string(l.rows) +
                                 " and " + std::to_string(h.rows))
                                    .c_str());
        const BoxesView view{l.data, h.data, l.rows};
        if (l.on_cuda()) {
          check_device_backend(backend, builder);
          auto* t = new PyDeviceBvh;
          nb::object obj = nb::cast(t, nb::rv_policy::take_ownership);
          t->device = l.device_id;
          t->bvh = build_on_device(view, o, l.device_id, caller_stream(l.object, l.device_id));
          t->kind = Kind::boxes;
          t->lo = std::move(l);
          t->hi = std::move(h);
          return obj;
        }
        o.backend = be;
        Bvh bvh = host_build_boxes(view, o, builder);
        auto* t = new PyBvh;
        nb::object obj = nb::cast(t, nb::rv_policy::take_ownership);
        t->bvh = std::move(bvh);
        t->kind = Kind::boxes;
        t->lo = std::move(l);
        t->hi = std::move(h);
        return obj;
      },
      "lo"_a, "hi"_a, nb::kw_only(), "backend"_a = "auto", "preset"_a = "balanced", "builder"_a = "hlbvh",
      "options"_a,
      nb::sig("def build_boxes(lo: ArrayLike, hi: ArrayLike, *, backend: str = 'auto', preset: str = 'balanced', "
              "builder: str = 'hlbvh', **options: int | float) -> Bvh | DeviceBvh"),
      kBuildBoxesDoc);

  m.def(
      "preset_options",
      [](const std::string& preset) {
        const Options o = preset_options(parse_preset(preset));
        nb::dict d;
        d["morton_bits"] = o.morton_bits;
        d["cluster_bits"] = o.cluster_bits;
        d["extra_cluster_bits"] = o.extra_cluster_bits;
        d["size_bits"] = o.size_bits;
        d["fit_cells"] = o.fit_cells;
        d["sah_bins"] = o.sah_bins;
        d["bottom_merge_size"] = o.bottom_merge_size;
        d["max_leaf_size"] = o.max_leaf_size;
        d["traversal_cost"] = o.traversal_cost;
        d["intersection_cost"] = o.intersection_cost;
        d["threads"] = o.threads;
        return d;
      },
      "preset"_a = "balanced",
      "The build options of a preset ('fast', 'balanced' or 'quality') as a dict of the keyword\n"
      "options build() takes.");
}

}  // namespace hlbvh::py
