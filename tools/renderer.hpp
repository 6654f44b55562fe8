// The picture behind `hlbvh render`: one primary ray per pixel through hlbvh::intersect, shown
// shaded (headlight Lambert on grey) and as a heat map of the nodes each ray visited.
#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <vector>

#include "hlbvh/bvh.hpp"
#include "hlbvh/input.hpp"
#include "hlbvh/query.hpp"
#include "image.hpp"

namespace hlbvh::render {

enum class View { shaded, heat, both };

using Point = std::array<float, 3>;

/// A pinhole camera: vertical field of view `fov_deg`, +y up unless looking along y.
struct Camera {
  Point eye, look, up;
  float fov_deg = 45.0f;
};

struct RenderSettings {
  int width = 640, height = 360;  ///< of one panel
  View view = View::both;
  std::optional<Point> eye, look;  ///< unset: fitted to the scene's box
  int threads = 0;                 ///< 0: all cores
};

/// Looks at the centre of the box [lo, hi] (or `look`) from a fixed diagonal direction (or from
/// `eye`), far enough that the box's bounding sphere fills the view.
[[nodiscard]] Camera fit_camera(const Point& lo, const Point& hi, int width, int height,
                                const std::optional<Point>& eye = {}, const std::optional<Point>& look = {});

/// One ray per pixel centre, row-major from the top-left pixel.
[[nodiscard]] std::vector<Ray> primary_rays(const Camera& camera, int width, int height);

inline constexpr Rgb kBackground{18, 24, 52};  // dark blue; a shaded hit is always grey
inline constexpr Rgb kLegendText{235, 235, 235};

/// The colour of heat value `x` in [0, 1] (an approximation of the "inferno" ramp).
[[nodiscard]] Rgb heat_colour(float x);

struct Rendered {
  Image image;
  Camera camera;
  std::vector<RayHit> hits;           ///< per pixel of a panel
  std::vector<std::uint32_t> visits;  ///< nodes visited per pixel
  std::uint32_t max_visits = 0;       ///< the top of the heat map's scale
  int heat_x = 0;                     ///< left edge of the heat panel in `image` (-1: none)
  int bar_x = 0;                      ///< left edge of the colour bar's area (-1: none)
  double trace_ms = 0;
};

/// Renders the tree of `mesh`. Throws hlbvh::InvalidInput for a size below 1 x 1 or above
/// 16384 on a side.
[[nodiscard]] Rendered render(const Bvh& bvh, const TriangleMeshView& mesh, const RenderSettings& settings);

}  // namespace hlbvh::render
