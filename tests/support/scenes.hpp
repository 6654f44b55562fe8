// Scene generators for the tests: every shape that has broken a BVH builder somewhere, made
// reproducible by a seed. Header-only; all in namespace hlbvh::test.
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include "hlbvh/input.hpp"

namespace hlbvh::test {

using Vec3 = std::array<float, 3>;

/// An owned triangle mesh: a soup (three vertices per triangle) unless `indexed`.
struct Scene {
  std::vector<float> vertices;         // x, y, z per vertex
  std::vector<std::uint32_t> indices;  // three per triangle when indexed
  bool indexed = false;
  std::string name;

  [[nodiscard]] TriangleMeshView view() const {
    if (indexed) return {vertices.data(), vertices.size() / 3, indices.data(), indices.size() / 3};
    return {vertices.data(), vertices.size() / 3, nullptr, 0};
  }
  [[nodiscard]] std::size_t triangle_count() const {
    return indexed ? indices.size() / 3 : vertices.size() / 9;
  }
  /// The three coordinates of vertex j (0..2) of triangle t.
  [[nodiscard]] const float* vertex(std::size_t t, int j) const {
    const std::size_t v = indexed ? indices[3 * t + j] : 3 * t + j;
    return vertices.data() + 3 * v;
  }
  /// The library's rule: a triangle is valid when its nine coordinates are finite.
  [[nodiscard]] bool valid(std::size_t t) const {
    for (int j = 0; j < 3; ++j) {
      for (int k = 0; k < 3; ++k) {
        if (!std::isfinite(vertex(t, j)[k])) return false;
      }
    }
    return true;
  }
  [[nodiscard]] std::size_t valid_count() const {
    std::size_t n = 0;
    for (std::size_t t = 0; t < triangle_count(); ++t) n += valid(t) ? 1 : 0;
    return n;
  }
  /// Appends a soup triangle.
  void add(const Vec3& a, const Vec3& b, const Vec3& c) {
    for (const Vec3* v : {&a, &b, &c}) vertices.insert(vertices.end(), v->begin(), v->end());
  }
};

/// Owned boxes, for the box entry points.
struct BoxSet {
  std::vector<float> lo, hi;  // x, y, z per box
  std::string name;
  [[nodiscard]] BoxesView view() const { return {lo.data(), hi.data(), lo.size() / 3}; }
  [[nodiscard]] std::size_t count() const { return lo.size() / 3; }
};

namespace detail {

struct Rng {
  std::mt19937 gen;
  explicit Rng(std::uint32_t seed) : gen(seed) {}
  float uniform(float a, float b) { return std::uniform_real_distribution<float>(a, b)(gen); }
  float normal(float sigma) { return std::normal_distribution<float>(0.0f, sigma)(gen); }
  int below(int n) { return std::uniform_int_distribution<int>(0, n - 1)(gen); }
  Vec3 in_cube(float r) { return {uniform(-r, r), uniform(-r, r), uniform(-r, r)}; }
  Vec3 around(const Vec3& c, float r) {
    return {c[0] + uniform(-r, r), c[1] + uniform(-r, r), c[2] + uniform(-r, r)};
  }
  // A random unit vector.
  Vec3 direction() {
    for (;;) {
      const Vec3 d = in_cube(1.0f);
      const float len = std::sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
      if (len > 0.1f && len <= 1.0f) return {d[0] / len, d[1] / len, d[2] / len};
    }
  }
};

inline Scene named(Scene s, const std::string& kind, std::size_t n, std::uint32_t seed) {
  s.name = kind + "/n=" + std::to_string(n) + "/seed=" + std::to_string(seed);
  return s;
}

}  // namespace detail

/// Small random triangles (edge ~0.1) in the cube [-1, 1]^3, times `scale`.
inline Scene uniform_scene(std::size_t n, std::uint32_t seed, float scale = 1.0f) {
  detail::Rng rng(seed);
  Scene s;
  for (std::size_t i = 0; i < n; ++i) {
    const Vec3 c = rng.in_cube(1.0f);
    Vec3 v[3];
    for (Vec3& p : v) {
      p = rng.around(c, 0.1f);
      for (float& x : p) x *= scale;
    }
    s.add(v[0], v[1], v[2]);
  }
  return detail::named(std::move(s), "uniform", n, seed);
}

/// A few dense Gaussian blobs far apart.
inline Scene clustered_scene(std::size_t n, std::uint32_t seed) {
  detail::Rng rng(seed);
  std::vector<Vec3> centres(2 + rng.below(4));
  for (Vec3& c : centres) c = rng.in_cube(10.0f);
  Scene s;
  for (std::size_t i = 0; i < n; ++i) {
    const Vec3& c = centres[rng.below(static_cast<int>(centres.size()))];
    const Vec3 p = {c[0] + rng.normal(0.2f), c[1] + rng.normal(0.2f), c[2] + rng.normal(0.2f)};
    s.add(rng.around(p, 0.02f), rng.around(p, 0.02f), rng.around(p, 0.02f));
  }
  return detail::named(std::move(s), "clustered", n, seed);
}

/// A ground of four huge triangles (20 km across) with a dense tiny object (1 m) in the middle.
inline Scene teapot_stadium_scene(std::size_t n, std::uint32_t seed) {
  detail::Rng rng(seed);
  Scene s;
  const float g = 1e4f;
  const Vec3 ground[4][3] = {{{-g, 0, -g}, {g, 0, -g}, {0, 0, 0}},
                             {{g, 0, -g}, {g, 0, g}, {0, 0, 0}},
                             {{g, 0, g}, {-g, 0, g}, {0, 0, 0}},
                             {{-g, 0, g}, {-g, 0, -g}, {0, 0, 0}}};
  for (std::size_t i = 0; i < std::min<std::size_t>(n, 4); ++i) s.add(ground[i][0], ground[i][1], ground[i][2]);
  for (std::size_t i = 4; i < n; ++i) {
    const Vec3 c = rng.around({0.0f, 1.0f, 0.0f}, 0.5f);
    s.add(rng.around(c, 0.005f), rng.around(c, 0.005f), rng.around(c, 0.005f));
  }
  return detail::named(std::move(s), "teapot_stadium", n, seed);
}

/// Every vertex of every triangle at the same point.
inline Scene one_point_scene(std::size_t n, std::uint32_t seed) {
  detail::Rng rng(seed);
  const Vec3 p = rng.in_cube(5.0f);
  Scene s;
  for (std::size_t i = 0; i < n; ++i) s.add(p, p, p);
  return detail::named(std::move(s), "one_point", n, seed);
}

/// Long thin needles (length 2, width 1e-4) in random directions.
inline Scene sliver_scene(std::size_t n, std::uint32_t seed) {
  detail::Rng rng(seed);
  Scene s;
  for (std::size_t i = 0; i < n; ++i) {
    const Vec3 c = rng.in_cube(1.0f);
    const Vec3 d = rng.direction();
    const Vec3 w = rng.direction();
    s.add({c[0] - d[0], c[1] - d[1], c[2] - d[2]}, {c[0] + d[0], c[1] + d[1], c[2] + d[2]},
          {c[0] + 1e-4f * w[0], c[1] + 1e-4f * w[1], c[2] + 1e-4f * w[2]});
  }
  return detail::named(std::move(s), "sliver", n, seed);
}

/// The uniform scene at the ~1e30 scale: squared extents overflow floats.
inline Scene huge_scene(std::size_t n, std::uint32_t seed) {
  return detail::named(uniform_scene(n, seed, 1e30f), "huge", n, seed);
}

/// The uniform scene at the ~1e-30 scale: squared extents underflow floats.
inline Scene tiny_scene(std::size_t n, std::uint32_t seed) {
  return detail::named(uniform_scene(n, seed, 1e-30f), "tiny", n, seed);
}

/// The uniform scene with about one triangle in six given a NaN, +Inf or -Inf coordinate.
inline Scene nan_scene(std::size_t n, std::uint32_t seed) {
  Scene s = uniform_scene(n, seed);
  detail::Rng rng(seed ^ 0x9e3779b9u);
  const float bad[3] = {std::numeric_limits<float>::quiet_NaN(), std::numeric_limits<float>::infinity(),
                        -std::numeric_limits<float>::infinity()};
  for (std::size_t t = 0; t < n; ++t) {
    if (rng.below(6) == 0) s.vertices[9 * t + rng.below(9)] = bad[rng.below(3)];
  }
  return detail::named(std::move(s), "nan", n, seed);
}

/// Zero-area triangles: collinear vertices, a repeated vertex, or all three equal.
inline Scene degenerate_scene(std::size_t n, std::uint32_t seed) {
  detail::Rng rng(seed);
  Scene s;
  for (std::size_t i = 0; i < n; ++i) {
    const Vec3 a = rng.in_cube(1.0f);
    const Vec3 b = rng.around(a, 0.1f);
    switch (rng.below(3)) {
      case 0: {  // collinear: c on the line through a and b
        const float u = rng.uniform(-1.0f, 2.0f);
        s.add(a, b, {a[0] + u * (b[0] - a[0]), a[1] + u * (b[1] - a[1]), a[2] + u * (b[2] - a[2])});
        break;
      }
      case 1: s.add(a, b, a); break;
      default: s.add(a, a, a); break;
    }
  }
  return detail::named(std::move(s), "degenerate", n, seed);
}

/// An indexed height field of nx * ny cells (two triangles each) with shared vertices, over a
/// grid of unit spacing, heights uniform in [0, height): with heights of several units (noise
/// above the spacing) the triangles are typically longer in y than in x and z.
inline Scene grid_scene(std::size_t nx, std::size_t ny, std::uint32_t seed, float height = 0.3f) {
  detail::Rng rng(seed);
  Scene s;
  s.indexed = true;
  for (std::size_t j = 0; j <= ny; ++j) {
    for (std::size_t i = 0; i <= nx; ++i) {
      s.vertices.insert(s.vertices.end(), {float(i), rng.uniform(0.0f, height), float(j)});
    }
  }
  const auto at = [&](std::size_t i, std::size_t j) { return static_cast<std::uint32_t>(j * (nx + 1) + i); };
  for (std::size_t j = 0; j < ny; ++j) {
    for (std::size_t i = 0; i < nx; ++i) {
      s.indices.insert(s.indices.end(), {at(i, j), at(i + 1, j), at(i + 1, j + 1)});
      s.indices.insert(s.indices.end(), {at(i, j), at(i + 1, j + 1), at(i, j + 1)});
    }
  }
  return detail::named(std::move(s), "grid", 2 * nx * ny, seed);
}

/// The same triangles as an indexed mesh, vertices stored in reverse so indices are not trivial.
inline Scene indexed_copy(const Scene& soup) {
  Scene s;
  s.indexed = true;
  s.name = soup.name + "/indexed";
  const std::size_t nv = soup.vertices.size() / 3;
  for (std::size_t v = nv; v-- > 0;) {
    s.vertices.insert(s.vertices.end(), soup.vertices.begin() + 3 * v, soup.vertices.begin() + 3 * v + 3);
  }
  for (std::size_t v = 0; v < nv; ++v) s.indices.push_back(static_cast<std::uint32_t>(nv - 1 - v));
  return s;
}

/// A mix of every kind above with random sizes: about 1 in 10 empty, 1 in 10 a single triangle,
/// the rest log-uniform up to ~3000; about a third of the soups given as indexed meshes.
inline std::vector<Scene> property_scenes(int count, std::uint32_t seed) {
  detail::Rng rng(seed);
  std::vector<Scene> scenes;
  for (int i = 0; i < count; ++i) {
    const int pick = rng.below(10);
    const std::size_t n = pick == 0 ? 0 : pick == 1 ? 1 : std::size_t(std::exp(rng.uniform(std::log(2.0f), std::log(3000.0f))));
    const auto s = static_cast<std::uint32_t>(rng.gen());
    Scene scene;
    switch (i % 10) {
      case 0: scene = uniform_scene(n, s); break;
      case 1: scene = clustered_scene(n, s); break;
      case 2: scene = teapot_stadium_scene(n, s); break;
      case 3: scene = one_point_scene(n, s); break;
      case 4: scene = sliver_scene(n, s); break;
      case 5: scene = huge_scene(n, s); break;
      case 6: scene = tiny_scene(n, s); break;
      case 7: scene = nan_scene(n, s); break;
      case 8: scene = degenerate_scene(n, s); break;
      default: {
        const std::size_t nx = 1 + n / 40;
        scene = grid_scene(nx, std::max<std::size_t>(1, n / (2 * nx)), s);
        break;
      }
    }
    if (!scene.indexed && n > 0 && rng.below(3) == 0) scene = indexed_copy(scene);
    scenes.push_back(std::move(scene));
  }
  return scenes;
}

/// The triangles' boxes as a BoxSet (an invalid triangle gives a box with a NaN), plus
/// about one in eight boxes inverted on an axis when `invert` is set.
inline BoxSet boxes_of(const Scene& scene, bool invert = false, std::uint32_t seed = 1) {
  detail::Rng rng(seed);
  BoxSet b;
  b.name = scene.name + "/boxes";
  for (std::size_t t = 0; t < scene.triangle_count(); ++t) {
    Vec3 lo, hi;
    for (int k = 0; k < 3; ++k) {
      const float* v[3] = {scene.vertex(t, 0), scene.vertex(t, 1), scene.vertex(t, 2)};
      lo[k] = std::min({v[0][k], v[1][k], v[2][k]});
      hi[k] = std::max({v[0][k], v[1][k], v[2][k]});
    }
    if (!scene.valid(t)) lo[0] = std::numeric_limits<float>::quiet_NaN();
    if (invert && rng.below(8) == 0) {
      const int k = rng.below(3);
      hi[k] = lo[k] - 1.0f - std::abs(lo[k]);
    }
    b.lo.insert(b.lo.end(), lo.begin(), lo.end());
    b.hi.insert(b.hi.end(), hi.begin(), hi.end());
  }
  return b;
}

}  // namespace hlbvh::test
