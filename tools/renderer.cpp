// Camera fitting, primary rays, shading, the heat ramp and the colour bar with its legend.
#include "renderer.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <string>

#include "font.hpp"
#include "hlbvh/errors.hpp"

namespace hlbvh::render {

namespace {

Point sub(const Point& a, const Point& b) { return {a[0] - b[0], a[1] - b[1], a[2] - b[2]}; }
Point cross(const Point& a, const Point& b) {
  return {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
}
float dot(const Point& a, const Point& b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
/// The unit vector along n, or 0 where it has none. In double: the squares of a float vector
/// past ~1e19 overflow a float (the fitted camera of a large scene went to infinity).
Point unit(const double (&n)[3]) {
  const double len = std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
  if (!(len > 0) || !std::isfinite(len)) return {0, 0, 0};
  return {static_cast<float>(n[0] / len), static_cast<float>(n[1] / len), static_cast<float>(n[2] / len)};
}
Point normalised(const Point& a) { return unit({a[0], a[1], a[2]}); }
/// Triangle (a, b, c)'s unit normal, or 0 for a degenerate one; in double, where the edges and
/// products of float coordinates cannot overflow.
Point unit_normal(const Point& a, const Point& b, const Point& c) {
  const double u[3] = {double(b[0]) - a[0], double(b[1]) - a[1], double(b[2]) - a[2]};
  const double v[3] = {double(c[0]) - a[0], double(c[1]) - a[1], double(c[2]) - a[2]};
  return unit({u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]});
}

// The camera's frame: forward, right and up of unit length.
struct Frame {
  Point forward, right, up;
};

Frame frame_of(const Camera& c) {
  Frame f;
  f.forward = normalised(sub(c.look, c.eye));
  Point up = c.up;
  if (std::abs(dot(normalised(up), f.forward)) > 0.999f) up = {0, 0, 1};  // looking straight along y
  f.right = normalised(cross(f.forward, up));
  f.up = cross(f.right, f.forward);
  return f;
}

constexpr float kPi = 3.14159265358979f;
constexpr int kBarWidth = 14, kLegendScale = 2;

}  // namespace

Camera fit_camera(const Point& lo, const Point& hi, int width, int height, const std::optional<Point>& eye,
                  const std::optional<Point>& look) {
  Camera c;
  c.up = {0, 1, 0};
  const Point centre = {lo[0] * 0.5f + hi[0] * 0.5f, lo[1] * 0.5f + hi[1] * 0.5f, lo[2] * 0.5f + hi[2] * 0.5f};
  c.look = look ? *look : centre;
  if (eye) {
    c.eye = *eye;
    // A camera with no direction would cast NaN rays and write a blank image.
    if (c.eye[0] == c.look[0] && c.eye[1] == c.look[1] && c.eye[2] == c.look[2])
      throw InvalidOption("the eye and the point looked at must differ (both at " + std::to_string(c.eye[0]) +
                          "," + std::to_string(c.eye[1]) + "," + std::to_string(c.eye[2]) + ")");
    return c;
  }
  // The bounding sphere in the narrower of the two fields of view.
  // In double: the squared extent of a scene past ~1e19 overflows a float, and the camera
  // went to infinity (a blank image).
  double r2 = 0;
  for (int k = 0; k < 3; ++k) {
    const double h = double(hi[k]) * 0.5 - double(lo[k]) * 0.5;
    r2 += h * h;
  }
  const double radius = r2 > 0 ? std::sqrt(r2) : 1.0;
  const double tan_v = std::tan(double(c.fov_deg) * double(kPi) / 360.0);
  const double tan_min = std::min(tan_v, tan_v * double(width) / double(height));
  const double dist = radius / std::sin(std::atan(tan_min)) * 1.02;
  const Point dir = normalised({1.0f, 0.7f, 1.4f});  // from the front right, a little above
  for (int k = 0; k < 3; ++k) c.eye[k] = static_cast<float>(double(c.look[k]) + double(dir[k]) * dist);
  if (!std::isfinite(c.eye[0]) || !std::isfinite(c.eye[1]) || !std::isfinite(c.eye[2]))
    throw InvalidOption("the scene is too large for a camera in float range; give --eye and --look");
  return c;
}

std::vector<Ray> primary_rays(const Camera& camera, int width, int height) {
  const Frame f = frame_of(camera);
  const float tan_v = std::tan(camera.fov_deg * kPi / 360.0f);
  const float aspect = float(width) / float(height);
  std::vector<Ray> rays(static_cast<std::size_t>(width) * height);
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < width; ++x) {
      const float px = (2.0f * (float(x) + 0.5f) / float(width) - 1.0f) * tan_v * aspect;
      const float py = (1.0f - 2.0f * (float(y) + 0.5f) / float(height)) * tan_v;
      Point d;
      for (int k = 0; k < 3; ++k) d[k] = f.forward[k] + px * f.right[k] + py * f.up[k];
      d = normalised(d);
      Ray& r = rays[static_cast<std::size_t>(y) * width + x];
      for (int k = 0; k < 3; ++k) {
        r.origin[k] = camera.eye[k];
        r.dir[k] = d[k];
      }
    }
  }
  return rays;
}

Rgb heat_colour(float x) {
  // Samples of the inferno ramp at eight evenly spaced points, linearly interpolated.
  static constexpr float kStops[8][3] = {{0, 0, 4},     {40, 11, 84},   {101, 21, 110}, {159, 42, 99},
                                         {212, 72, 66}, {245, 125, 21}, {250, 193, 39}, {252, 255, 164}};
  x = std::clamp(x, 0.0f, 1.0f) * 7.0f;
  const int i = std::min(6, static_cast<int>(x));
  const float f = x - float(i);
  auto mix = [&](int k) {
    return static_cast<std::uint8_t>(std::lround(kStops[i][k] + f * (kStops[i + 1][k] - kStops[i][k])));
  };
  return {mix(0), mix(1), mix(2)};
}

namespace {

Rgb shade(const TriangleMeshView& mesh, const Ray& ray, const RayHit& hit) {
  if (hit.prim == kNoPrim) return kBackground;
  auto vertex = [&](int j) {
    const std::size_t v = mesh.indices ? mesh.indices[3 * std::size_t(hit.prim) + j] : 3 * std::size_t(hit.prim) + j;
    return Point{mesh.vertices[3 * v], mesh.vertices[3 * v + 1], mesh.vertices[3 * v + 2]};
  };
  const Point a = vertex(0), b = vertex(1), c = vertex(2);
  const Point n = unit_normal(a, b, c);
  const Point d = {ray.dir[0], ray.dir[1], ray.dir[2]};
  const float lambert = std::abs(dot(n, d));  // headlight, double-sided
  const auto g = static_cast<std::uint8_t>(std::lround(45.0f + 200.0f * lambert));
  return {g, g, g};
}

// The vertical bar from 0 (bottom) to max (top), the max written above it, 0 below.
void draw_colour_bar(Image& img, int x0, int height, std::uint32_t max_visits) {
  const int glyph_h = kGlyphHeight * kLegendScale;
  const int top = 6 + glyph_h + 4, bottom = height - 6 - glyph_h - 4;
  for (int y = top; y < bottom; ++y) {
    const float v = bottom - 1 > top ? float(bottom - 1 - y) / float(bottom - 1 - top) : 1.0f;
    for (int x = 0; x < kBarWidth; ++x) img.set(x0 + 6 + x, y, heat_colour(v));
  }
  draw_text(img, std::to_string(max_visits), x0 + 6, 6, kLegendScale, kLegendText);
  draw_text(img, "0", x0 + 6, height - 6 - glyph_h, kLegendScale, kLegendText);
}

}  // namespace

Rendered render(const Bvh& bvh, const TriangleMeshView& mesh, const RenderSettings& s) {
  if (s.width < 1 || s.height < 1 || s.width > 16384 || s.height > 16384)
    throw InvalidInput("render: image size " + std::to_string(s.width) + " x " + std::to_string(s.height) +
                       " (each side must be 1 to 16384)");
  Rendered out;
  Point lo{-1, -1, -1}, hi{1, 1, 1};
  if (!bvh.empty()) {
    for (int k = 0; k < 3; ++k) {
      lo[k] = bvh.nodes[0].lo[k];
      hi[k] = bvh.nodes[0].hi[k];
    }
  }
  out.camera = fit_camera(lo, hi, s.width, s.height, s.eye, s.look);
  const std::vector<Ray> rays = primary_rays(out.camera, s.width, s.height);
  out.hits.resize(rays.size());
  out.visits.resize(rays.size());
  QueryStats stats;
  stats.nodes_per_query = out.visits.data();
  QueryOptions options;
  options.threads = s.threads;
  const auto t0 = std::chrono::steady_clock::now();
  intersect(bvh, mesh, rays.data(), rays.size(), out.hits.data(), &stats, options);
  out.trace_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  out.max_visits = stats.max_nodes_visited;

  const bool shaded = s.view != View::heat, heat = s.view != View::shaded;
  const int bar_area = std::max(kBarWidth + 12, text_width(std::to_string(out.max_visits), kLegendScale) + 12);
  const int width = (shaded ? s.width : 0) + (heat ? s.width + bar_area : 0);
  out.image = Image(width, s.height, kBackground);
  out.heat_x = heat ? (shaded ? s.width : 0) : -1;
  out.bar_x = heat ? out.heat_x + s.width : -1;
  for (int y = 0; y < s.height; ++y) {
    for (int x = 0; x < s.width; ++x) {
      const std::size_t i = static_cast<std::size_t>(y) * s.width + x;
      if (shaded) out.image.set(x, y, shade(mesh, rays[i], out.hits[i]));
      if (heat) {
        const float v = out.max_visits ? float(out.visits[i]) / float(out.max_visits) : 0.0f;
        out.image.set(out.heat_x + x, y, heat_colour(v));
      }
    }
  }
  if (heat) draw_colour_bar(out.image, out.bar_x, s.height, out.max_visits);
  return out;
}

}  // namespace hlbvh::render
