// Bvh.ray_cast / occluded / closest_point / overlaps: numpy batches over hlbvh's query API.
#include <nanobind/nanobind.h>
#include <nanobind/stl/string.h>

#include <cmath>
#include <cstdint>
#include <limits>
#include <shared_mutex>
#include <string>
#include <vector>

#include "bindings.hpp"
#include "hlbvh/errors.hpp"
#include "hlbvh/query.hpp"

namespace hlbvh::py {

using namespace nb::literals;

namespace {

// namedtuple types, created with the module, kept for the life of the process.
PyObject* ray_hits_type = nullptr;
PyObject* closest_points_type = nullptr;
PyObject* overlaps_type = nullptr;

PyObject* named_tuple(nb::module_& m, const char* name, const char* fields, const char* doc) {
  nb::object t = nb::module_::import_("collections").attr("namedtuple")(name, fields);
  t.attr("__module__") = "hlbvh";
  t.attr("__doc__") = doc;
  m.attr(name) = t;
  return t.release().ptr();
}

QueryOptions query_options(const std::string& backend, int threads) {
  QueryOptions q;
  q.backend = parse_backend(backend);
  q.threads = threads;  // checked by the query (query/host_checks.hpp)
  return q;
}

std::vector<Ray> make_rays(nb::handle origins, nb::handle dirs, nb::handle t_min, nb::handle t_max) {
  const Points o = import_points(origins, "origins");
  const Points d = import_points(dirs, "dirs");
  if (o.rows != d.rows)
    throw nb::value_error(("origins and dirs must have the same number of rows, got " + std::to_string(o.rows) +
                           " and " + std::to_string(d.rows))
                              .c_str());
  const std::vector<float> lo = import_scalars(t_min, o.rows, "t_min");
  const std::vector<float> hi = import_scalars(t_max, o.rows, "t_max");
  std::vector<Ray> rays(o.rows);
  for (std::size_t i = 0; i < o.rows; ++i) {
    for (int k = 0; k < 3; ++k) {
      rays[i].origin[k] = o.data[3 * i + k];
      rays[i].dir[k] = d.data[3 * i + k];
    }
    rays[i].t_min = lo[i];
    rays[i].t_max = hi[i];
  }
  return rays;
}

std::int64_t prim_or_minus_one(std::uint32_t prim) { return prim == kNoPrim ? -1 : static_cast<std::int64_t>(prim); }

constexpr const char* kMeshArgs = R"doc(    vertices, faces: the mesh; None: the tree's own arrays (faces None: the tree's faces, a soup
        when it has none). Needed for a tree loaded without a mesh.
    backend: 'cpu' (default), 'cuda' (uploads tree, mesh and queries, same answers bit for bit)
        or 'auto'.
    threads: CPU worker threads, 0 = all cores.
)doc";

}  // namespace

void register_queries(nb::class_<PyBvh>& cls, nb::module_& m) {
  ray_hits_type = named_tuple(m, "RayHits", "t prim u v",
                              "Closest hits of a ray batch: t (float32; inf for a miss), prim (int64 triangle "
                              "index; -1 for a miss), u, v (float32 barycentrics: the hit point is "
                              "(1-u-v)*v0 + u*v1 + v*v2).");
  closest_points_type = named_tuple(
      m, "ClosestPoints", "distance prim point u v",
      "Closest points on the mesh: distance (float32; inf beyond max_dist), prim (int64; -1 beyond max_dist), "
      "point ((N, 3) float32; NaN beyond max_dist), u, v (float32 barycentrics of point on prim).");
  overlaps_type = named_tuple(m, "Overlaps", "offsets prims",
                              "Box overlaps in CSR form: the primitives overlapping query box q are "
                              "prims[offsets[q]:offsets[q+1]], ascending (int64 arrays).");

  cls.def(
         "ray_cast",
         [](const PyBvh& self, nb::handle origins, nb::handle dirs, nb::handle t_min, nb::handle t_max,
            nb::handle vertices, nb::handle faces, const std::string& backend, int threads) {
           const QueryOptions qo = query_options(backend, threads);
           const MeshArgs mesh = mesh_args(self, vertices, faces, "ray_cast");
           const std::vector<Ray> rays = make_rays(origins, dirs, t_min, t_max);
           const std::size_t n = rays.size();
           std::vector<RayHit> hits(n);
           {
             nb::gil_scoped_release release;
             std::shared_lock lock(self.mutex);
             intersect(self.bvh, mesh.view(), rays.data(), n, hits.data(), nullptr, qo);
           }
           std::vector<float> t(n), u(n), v(n);
           std::vector<std::int64_t> prim(n);
           for (std::size_t i = 0; i < n; ++i) {
             t[i] = hits[i].t;
             prim[i] = prim_or_minus_one(hits[i].prim);
             u[i] = hits[i].u;
             v[i] = hits[i].v;
           }
           return nb::handle(ray_hits_type)(numpy_array(std::move(t), {n}), numpy_array(std::move(prim), {n}),
                                            numpy_array(std::move(u), {n}), numpy_array(std::move(v), {n}));
         },
         "origins"_a, "dirs"_a, "t_min"_a = 0.0, "t_max"_a = std::numeric_limits<double>::infinity(),
         "vertices"_a = nb::none(), "faces"_a = nb::none(), nb::kw_only(), "backend"_a = "cpu", "threads"_a = 0,
         nb::sig("def ray_cast(self, origins: ArrayLike, dirs: ArrayLike, t_min: float | ArrayLike = 0.0, "
                 "t_max: float | ArrayLike = math.inf, vertices: ArrayLike | None = None, "
                 "faces: ArrayLike | None = None, *, backend: str = 'cpu', threads: int = 0) -> RayHits"),
         (std::string(R"doc(Closest hit of each ray: the smallest t in [t_min, t_max], among equal t the
smallest triangle index (docs/QUERIES.md).

Args:
    origins, dirs: (N, 3) float arrays; dirs need not be normalised (t is in units of |dir|).
        A ray with a NaN/Inf component, a zero dir or a NaN t_min / t_max misses.
    t_min, t_max: numbers or (N,) arrays.
)doc") + kMeshArgs +
          R"doc(
Returns:
    hlbvh.RayHits(t, prim, u, v): t float32 (inf: miss), prim int64 (-1: miss), u, v float32.
)doc")
             .c_str())
      .def(
          "occluded",
          [](const PyBvh& self, nb::handle origins, nb::handle dirs, nb::handle t_min, nb::handle t_max,
             nb::handle vertices, nb::handle faces, const std::string& backend, int threads) {
            const QueryOptions qo = query_options(backend, threads);
            const MeshArgs mesh = mesh_args(self, vertices, faces, "occluded");
            const std::vector<Ray> rays = make_rays(origins, dirs, t_min, t_max);
            const std::size_t n = rays.size();
            std::vector<std::uint8_t> hit(n);
            {
              nb::gil_scoped_release release;
              std::shared_lock lock(self.mutex);
              occluded(self.bvh, mesh.view(), rays.data(), n, hit.data(), nullptr, qo);
            }
            return numpy_array(std::move(hit), {n}).attr("view")("bool");
          },
          "origins"_a, "dirs"_a, "t_min"_a = 0.0, "t_max"_a = std::numeric_limits<double>::infinity(),
          "vertices"_a = nb::none(), "faces"_a = nb::none(), nb::kw_only(), "backend"_a = "cpu", "threads"_a = 0,
          nb::sig("def occluded(self, origins: ArrayLike, dirs: ArrayLike, t_min: float | ArrayLike = 0.0, "
                  "t_max: float | ArrayLike = math.inf, vertices: ArrayLike | None = None, "
                  "faces: ArrayLike | None = None, *, backend: str = 'cpu', threads: int = 0) -> numpy.ndarray"),
          (std::string(R"doc(Any hit: True for each ray that hits some triangle within [t_min, t_max]
(shadow rays). Stops at the first hit found, so it is faster than ray_cast.

Args:
    origins, dirs: (N, 3) float arrays; t_min, t_max: numbers or (N,) arrays.
)doc") + kMeshArgs +
           "\nReturns:\n    (N,) bool numpy array.\n")
              .c_str())
      .def(
          "closest_point",
          [](const PyBvh& self, nb::handle points, double max_dist, nb::handle vertices, nb::handle faces,
             const std::string& backend, int threads) {
            const QueryOptions qo = query_options(backend, threads);
            const MeshArgs mesh = mesh_args(self, vertices, faces, "closest_point");
            const Points p = import_points(points, "points");
            const std::size_t n = p.rows;
            std::vector<ClosestPoint> out(n);
            {
              nb::gil_scoped_release release;
              std::shared_lock lock(self.mutex);
              closest_points(self.bvh, mesh.view(), p.data, n, static_cast<float>(max_dist), out.data(), nullptr, qo);
            }
            std::vector<float> dist(n), pt(3 * n), u(n), v(n);
            std::vector<std::int64_t> prim(n);
            for (std::size_t i = 0; i < n; ++i) {
              dist[i] = out[i].distance;
              prim[i] = prim_or_minus_one(out[i].prim);
              for (int k = 0; k < 3; ++k) pt[3 * i + k] = out[i].point[k];
              u[i] = out[i].u;
              v[i] = out[i].v;
            }
            return nb::handle(closest_points_type)(numpy_array(std::move(dist), {n}), numpy_array(std::move(prim), {n}),
                                                   numpy_array(std::move(pt), {n, 3}), numpy_array(std::move(u), {n}),
                                                   numpy_array(std::move(v), {n}));
          },
          "points"_a, "max_dist"_a = std::numeric_limits<double>::infinity(), "vertices"_a = nb::none(),
          "faces"_a = nb::none(), nb::kw_only(), "backend"_a = "cpu", "threads"_a = 0,
          nb::sig("def closest_point(self, points: ArrayLike, max_dist: float = math.inf, "
                  "vertices: ArrayLike | None = None, faces: ArrayLike | None = None, *, backend: str = 'cpu', "
                  "threads: int = 0) -> ClosestPoints"),
          (std::string(R"doc(Closest point on the mesh to each query point, within max_dist.

Ties: the smallest distance, then the smallest triangle index.

Args:
    points: (N, 3) float array.
    max_dist: >= 0, may be inf (NaN or negative: hlbvh.InvalidInput).
)doc") + kMeshArgs +
           R"doc(
Returns:
    hlbvh.ClosestPoints(distance, prim, point, u, v): distance float32 (inf beyond max_dist or for
    a NaN point), prim int64 (-1 then), point (N, 3) float32 (NaN then), u, v float32.
)doc")
              .c_str())
      .def(
          "overlaps",
          [](const PyBvh& self, nb::handle box_lo, nb::handle box_hi, nb::handle a, nb::handle b, int threads) {
            QueryOptions qo;
            qo.threads = threads;  // checked by the query
            const Points ql = import_points(box_lo, "box_lo");
            const Points qh = import_points(box_hi, "box_hi");
            if (ql.rows != qh.rows)
              throw nb::value_error(("box_lo and box_hi must have the same number of rows, got " +
                                     std::to_string(ql.rows) + " and " + std::to_string(qh.rows))
                                        .c_str());
            OverlapResult r;
            if (self.kind == Kind::boxes) {
              const BoxArgs boxes = box_args(self, a, b, "overlaps");
              nb::gil_scoped_release release;
              std::shared_lock lock(self.mutex);
              r = overlaps(self.bvh, boxes.view(), ql.data, qh.data, ql.rows, qo);
            } else {
              const MeshArgs mesh = mesh_args(self, a, b, "overlaps");
              nb::gil_scoped_release release;
              std::shared_lock lock(self.mutex);
              r = overlaps(self.bvh, mesh.view(), ql.data, qh.data, ql.rows, qo);
            }
            std::vector<std::int64_t> offsets(r.offsets.begin(), r.offsets.end());
            std::vector<std::int64_t> prims(r.prims.begin(), r.prims.end());
            const std::size_t no = offsets.size(), np = prims.size();
            return nb::handle(overlaps_type)(numpy_array(std::move(offsets), {no}), numpy_array(std::move(prims), {np}));
          },
          "box_lo"_a, "box_hi"_a, "vertices"_a = nb::none(), "faces"_a = nb::none(), nb::kw_only(), "threads"_a = 0,
          nb::sig("def overlaps(self, box_lo: ArrayLike, box_hi: ArrayLike, vertices: ArrayLike | None = None, "
                  "faces: ArrayLike | None = None, *, threads: int = 0) -> Overlaps"),
          R"doc(The primitives whose box overlaps each query box (touching included), on the CPU.

A triangle's box is the min/max of its vertices. A NaN or inverted query box has none.

Args:
    box_lo, box_hi: (Q, 3) float arrays of query boxes.
    vertices, faces: the mesh (None: the tree's own); for a tree over boxes, its lo and hi.
    threads: CPU worker threads, 0 = all cores.

Returns:
    hlbvh.Overlaps(offsets, prims): box q overlaps prims[offsets[q]:offsets[q+1]] (ascending),
    both int64, offsets has Q + 1 entries.
)doc");
}

}  // namespace hlbvh::py
