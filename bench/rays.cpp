// Primary and diffuse ray sets.
#include "rays.hpp"

#include "renderer.hpp"

#include <fmt/core.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <stdexcept>

namespace hlbvh::bench {

namespace {

using P3 = std::array<double, 3>;

constexpr double kPi = 3.14159265358979323846;

P3 sub(const P3& a, const P3& b) { return {a[0] - b[0], a[1] - b[1], a[2] - b[2]}; }
P3 cross(const P3& a, const P3& b) {
  return {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
}
double dot(const P3& a, const P3& b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
P3 normalised(const P3& a) {
  const double len = std::sqrt(dot(a, a));
  return len > 0 ? P3{a[0] / len, a[1] / len, a[2] / len} : P3{0, 0, 0};
}

P3 vertex(const Mesh& m, std::size_t t, int k) {
  const std::size_t v = m.indices[3 * t + k];
  return {m.vertices[3 * v], m.vertices[3 * v + 1], m.vertices[3 * v + 2]};
}

// hlbvh::build leaves out triangles with a non-finite vertex; so do the ray sets.
bool finite_triangle(const Mesh& m, std::size_t t) {
  for (int k = 0; k < 3; ++k) {
    const P3 p = vertex(m, t, k);
    if (!std::isfinite(p[0]) || !std::isfinite(p[1]) || !std::isfinite(p[2])) return false;
  }
  return true;
}

// The box of the valid triangles, which is the root box of any of our trees.
void mesh_box(const Mesh& m, P3& lo, P3& hi) {
  lo = {INFINITY, INFINITY, INFINITY};
  hi = {-INFINITY, -INFINITY, -INFINITY};
  for (std::size_t t = 0; t < m.num_triangles(); ++t) {
    if (!finite_triangle(m, t)) continue;
    for (int k = 0; k < 3; ++k) {
      const P3 p = vertex(m, t, k);
      for (int a = 0; a < 3; ++a) {
        const double x = static_cast<float>(p[a]);
        lo[a] = std::min(lo[a], x);
        hi[a] = std::max(hi[a], x);
      }
    }
  }
  if (!(lo[0] <= hi[0])) lo = {-1, -1, -1}, hi = {1, 1, 1};  // no valid triangle: the renderer's default
}

// splitmix64: small, fast, and the same sequence on every platform.
struct Rng {
  std::uint64_t state;
  std::uint64_t next() {
    std::uint64_t z = (state += 0x9e3779b97f4a7c15ull);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
    return z ^ (z >> 31);
  }
  double uniform() { return static_cast<double>(next() >> 11) * 0x1p-53; }  // [0, 1)
};

void set_ray(Ray& r, const P3& origin, const P3& dir) {
  for (int k = 0; k < 3; ++k) {
    r.origin[k] = static_cast<float>(origin[k]);
    r.dir[k] = static_cast<float>(dir[k]);
  }
  r.t_min = 0.0f;
  r.t_max = INFINITY;
}

}  // namespace

RaySet primary_rays(const Mesh& mesh, int width, int height) {
  P3 lo, hi;
  mesh_box(mesh, lo, hi);
  // The renderer's own camera and rays, so the benchmark traces what `hlbvh render` shows.
  const render::Point flo{float(lo[0]), float(lo[1]), float(lo[2])}, fhi{float(hi[0]), float(hi[1]), float(hi[2])};
  const render::Camera cam = render::fit_camera(flo, fhi, width, height);
  RaySet s;
  s.name = "primary";
  s.how = fmt::format("{}x{} pinhole, fov {:.0f}°, eye ({:.4g}, {:.4g}, {:.4g}) looking at the box centre", width,
                      height, cam.fov_deg, cam.eye[0], cam.eye[1], cam.eye[2]);
  s.rays = render::primary_rays(cam, width, height);
  return s;
}

RaySet diffuse_rays(const Mesh& mesh, std::size_t count, std::uint64_t seed) {
  // Area CDF over the triangles (non-finite and zero-area triangles get no weight).
  std::vector<double> cdf(mesh.num_triangles());
  double total = 0;
  for (std::size_t t = 0; t < mesh.num_triangles(); ++t) {
    if (finite_triangle(mesh, t)) {
      const P3 a = vertex(mesh, t, 0);
      const P3 n = cross(sub(vertex(mesh, t, 1), a), sub(vertex(mesh, t, 2), a));
      const double area = 0.5 * std::sqrt(dot(n, n));
      if (std::isfinite(area)) total += area;
    }
    cdf[t] = total;
  }
  if (!(total > 0)) throw std::runtime_error("diffuse rays: the mesh has no triangle of non-zero area");
  P3 lo, hi;
  mesh_box(mesh, lo, hi);
  double scale = 0;
  for (int a = 0; a < 3; ++a) scale = std::max({scale, std::abs(lo[a]), std::abs(hi[a])});
  const double eps = std::ldexp(scale, -16);  // about 256 float ulps of the largest coordinate

  RaySet s;
  s.name = "diffuse";
  s.how = fmt::format("{} rays, seed {}, origin offset {:.3g} along the normal, cosine-distributed", count, seed,
                      eps);
  s.rays.resize(count);
  Rng rng{seed};
  for (std::size_t i = 0; i < count; ++i) {
    const double pick = rng.uniform() * total;
    std::size_t t = static_cast<std::size_t>(std::upper_bound(cdf.begin(), cdf.end(), pick) - cdf.begin());
    t = std::min(t, cdf.size() - 1);
    const P3 a = vertex(mesh, t, 0), b = vertex(mesh, t, 1), c = vertex(mesh, t, 2);
    // Uniform point: b0 = 1 - sqrt(r1), b1 = r2 sqrt(r1), b2 = the rest.
    const double su = std::sqrt(rng.uniform()), r2 = rng.uniform();
    const double b0 = 1.0 - su, b1 = r2 * su, b2 = 1.0 - b0 - b1;
    P3 n = normalised(cross(sub(b, a), sub(c, a)));
    if (rng.next() & 1) n = {-n[0], -n[1], -n[2]};  // the side the point is sampled on
    P3 origin;
    for (int k = 0; k < 3; ++k) origin[k] = b0 * a[k] + b1 * b[k] + b2 * c[k] + eps * n[k];
    // Orthonormal basis about n (Duff et al., "Building an Orthonormal Basis, Revisited", 2017).
    const double sign = std::copysign(1.0, n[2]);
    const double p = -1.0 / (sign + n[2]), q = n[0] * n[1] * p;
    const P3 tx = {1.0 + sign * n[0] * n[0] * p, sign * q, -sign * n[0]};
    const P3 ty = {q, sign + n[1] * n[1] * p, -n[1]};
    // Cosine-weighted: a uniform point of the unit disc lifted to the hemisphere.
    const double u1 = rng.uniform(), phi = 2.0 * kPi * rng.uniform();
    const double r = std::sqrt(u1), dz = std::sqrt(std::max(0.0, 1.0 - u1));
    P3 d;
    for (int k = 0; k < 3; ++k) d[k] = r * std::cos(phi) * tx[k] + r * std::sin(phi) * ty[k] + dz * n[k];
    set_ray(s.rays[i], origin, normalised(d));
  }
  return s;
}

}  // namespace hlbvh::bench
