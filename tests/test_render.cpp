// The renderer behind `hlbvh render`: background exactly where brute force finds no hit, grey
// shading where it does, the heat scale's top equal to the most nodes any ray visited (counted
// here with intersect's own stats), the legend drawn; and the CLI writing a PNG.
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <optional>
#include <string>
#include <vector>

#include "hlbvh/hlbvh.hpp"
#include "hlbvh/query.hpp"
#include "support/query_brute.hpp"
#include "support/scenes.hpp"
#include "support/shipped_scene.hpp"

#if HLBVH_HAVE_RENDER
#include "font.hpp"
#include "image.hpp"
#include "renderer.hpp"
#endif

namespace hlbvh {
namespace {

#if HLBVH_HAVE_RENDER

using render::Rgb;

TEST(Render, ACameraWithoutADirectionIsAnError) {
  const render::Point p = {1, 2, 3};
  EXPECT_THROW((void)render::fit_camera({0, 0, 0}, {1, 1, 1}, 8, 8, p, p), InvalidOption);
  EXPECT_NO_THROW((void)render::fit_camera({0, 0, 0}, {1, 1, 1}, 8, 8, p, render::Point{0, 0, 0}));
}

// A scene past ~1e19 overflowed the squares of the camera's fit and of the rays' frame in
// float: the eye went to infinity and the image was blank. A scene at the top of float range
// has no camera in float range: an error, not a blank image.
TEST(Render, AHugeSceneIsSeenAndShadedAndOneBeyondFloatRangeIsAnError) {
  const float v[9] = {0, 0, 0, 1e20f, 0, 0, 0, 1e20f, 0};
  const TriangleMeshView tri{v, 3, nullptr, 1};
  const Bvh bvh = build(tri);
  render::RenderSettings settings;
  settings.width = 32;
  settings.height = 32;
  settings.view = render::View::shaded;
  const render::Rendered r = render::render(bvh, tri, settings);
  std::size_t hits = 0;
  std::uint8_t brightest = 0;
  for (int y = 0; y < 32; ++y)
    for (int x = 0; x < 32; ++x) {
      const Rgb px = r.image.at(x, y);
      if (px == render::kBackground) continue;
      ++hits;
      brightest = std::max(brightest, px.r);
    }
  EXPECT_GT(hits, 32u * 32u / 20) << "the fitted camera must see the triangle";
  EXPECT_GT(brightest, 45) << "lit by the headlight, not black from an overflowed normal";
  EXPECT_THROW((void)render::fit_camera({0, 0, 0}, {3e38f, 3e38f, 0}, 8, 8, std::nullopt, std::nullopt),
               InvalidOption);
  // A tilted one whose edges' products overflow a float in two components (inf - inf: NaN).
  const float w[9] = {0, 0, 0, 2e19f, 1, 3e19f, 3e19f, 0, 2e19f};
  const TriangleMeshView tilted{w, 3, nullptr, 1};
  const render::Rendered t = render::render(build(tilted), tilted, settings);
  std::uint8_t lit = 0;
  for (int y = 0; y < 32; ++y)
    for (int x = 0; x < 32; ++x)
      if (t.image.at(x, y) != render::kBackground) lit = std::max(lit, t.image.at(x, y).r);
  EXPECT_GT(lit, 45);
}

TEST(Render, PixelsAgreeWithBruteForce) {
  const test::Scene s = test::uniform_scene(3000, 3);
  const Bvh bvh = build(s.view());
  render::RenderSettings settings;
  settings.width = 96;
  settings.height = 64;
  const render::Rendered r = render::render(bvh, s.view(), settings);
  ASSERT_EQ(r.image.height(), 64);
  ASSERT_EQ(r.heat_x, 96);
  ASSERT_GT(r.image.width(), 2 * 96);

  const std::vector<Ray> rays = render::primary_rays(r.camera, 96, 64);
  std::size_t hits = 0;
  for (int y = 0; y < 64; ++y) {
    for (int x = 0; x < 96; ++x) {
      const std::size_t i = static_cast<std::size_t>(y) * 96 + x;
      const RayHit want = test::brute_hit(s, rays[i]);
      const Rgb px = r.image.at(x, y);
      if (want.prim == kNoPrim) {
        ASSERT_EQ(px, render::kBackground) << "pixel " << x << "," << y << " has no hit";
      } else {
        ASSERT_NE(px, render::kBackground) << "pixel " << x << "," << y << " hits triangle " << want.prim;
        ASSERT_TRUE(px.r == px.g && px.g == px.b) << "shading is grey";
        ++hits;
      }
    }
  }
  EXPECT_GT(hits, 96u * 64u / 20) << "the fitted camera must see the scene";
  EXPECT_LT(hits, 96u * 64u) << "and some background";

  // The heat scale: its top is the largest count of nodes visited, counted independently.
  std::vector<std::uint32_t> visits(rays.size());
  std::vector<RayHit> out(rays.size());
  QueryStats stats;
  stats.nodes_per_query = visits.data();
  intersect(bvh, s.view(), rays.data(), rays.size(), out.data(), &stats);
  std::uint32_t max = 0;
  for (const std::uint32_t v : visits) max = std::max(max, v);
  ASSERT_GT(max, 1u);
  EXPECT_EQ(r.max_visits, max);
  EXPECT_EQ(r.visits, visits);
  // The pixels with the most visits have the top colour of the ramp, those with none the bottom.
  bool top_seen = false;
  for (int y = 0; y < 64; ++y) {
    for (int x = 0; x < 96; ++x) {
      const std::uint32_t v = visits[static_cast<std::size_t>(y) * 96 + x];
      const Rgb px = r.image.at(r.heat_x + x, y);
      EXPECT_EQ(px, render::heat_colour(float(v) / float(max)));
      if (v == max) {
        EXPECT_EQ(px, render::heat_colour(1.0f));
        top_seen = true;
      }
    }
  }
  EXPECT_TRUE(top_seen);
  // The legend: the digits of the maximum above the bar, exactly as the font draws them.
  render::Image legend(r.image.width() - r.bar_x, 64, render::kBackground);
  render::draw_text(legend, std::to_string(max), 6, 6, 2, render::kLegendText);
  std::size_t lit = 0;
  for (int y = 0; y < 6 + 10; ++y) {
    for (int x = 0; x < legend.width(); ++x) {
      ASSERT_EQ(r.image.at(r.bar_x + x, y), legend.at(x, y)) << x << "," << y;
      lit += legend.at(x, y) == render::kLegendText;
    }
  }
  EXPECT_GT(lit, 10u);
}

TEST(Render, ViewsAndCamera) {
  const test::Scene s = test::uniform_scene(300, 8);
  const Bvh bvh = build(s.view());
  render::RenderSettings settings;
  settings.width = 40;
  settings.height = 30;
  settings.view = render::View::shaded;
  const render::Rendered shaded = render::render(bvh, s.view(), settings);
  EXPECT_EQ(shaded.image.width(), 40);
  EXPECT_EQ(shaded.heat_x, -1);
  settings.view = render::View::heat;
  const render::Rendered heat = render::render(bvh, s.view(), settings);
  EXPECT_EQ(heat.heat_x, 0);
  EXPECT_GT(heat.image.width(), 40);
  // An explicit camera far away sees nothing but background.
  settings.view = render::View::shaded;
  settings.eye = render::Point{1000, 0, 0};
  settings.look = render::Point{2000, 0, 0};
  const render::Rendered away = render::render(bvh, s.view(), settings);
  for (int y = 0; y < 30; ++y)
    for (int x = 0; x < 40; ++x) ASSERT_EQ(away.image.at(x, y), render::kBackground);
  settings.width = 0;
  EXPECT_THROW((void)render::render(bvh, s.view(), settings), InvalidInput);
}

TEST(Render, HeatRampIsMonotoneInBrightness) {
  int last = -1;
  for (int i = 0; i <= 100; ++i) {
    const Rgb c = render::heat_colour(float(i) / 100.0f);
    const int lum = 299 * c.r + 587 * c.g + 114 * c.b;
    EXPECT_GE(lum, last) << i;
    last = lum;
  }
  EXPECT_EQ(render::heat_colour(-1.0f), render::heat_colour(0.0f));
  EXPECT_EQ(render::heat_colour(2.0f), render::heat_colour(1.0f));
}

#endif  // HLBVH_HAVE_RENDER

TEST(Render, CliWritesAPng) {
#ifndef HLBVH_CLI_PATH
  GTEST_SKIP() << "the hlbvh CLI is not built (HLBVH_CLI_PATH undefined)";
#else
  namespace fs = std::filesystem;
  const fs::path out = fs::temp_directory_path() / ("hlbvh_render_" + std::to_string(::getpid()) + ".png");
  const std::string cmd = std::string("'") + HLBVH_CLI_PATH + "' render '" + hlbvh::test::shipped_scene("bunny.ply") + "' --out '" +
                          out.string() + "' --width 64 --height 48 --view both >/dev/null";
  ASSERT_EQ(std::system(cmd.c_str()), 0) << cmd;
  std::ifstream in(out, std::ios::binary);
  std::string head(8, '\0');
  in.read(head.data(), 8);
  EXPECT_EQ(head, std::string("\x89PNG\r\n\x1a\n", 8));
  EXPECT_GT(fs::file_size(out), 200u);
  fs::remove(out);
  // A bad option is a usage error.
  const std::string bad = std::string("'") + HLBVH_CLI_PATH + "' render '" + hlbvh::test::shipped_scene("bunny.ply") +
                          "' --out /dev/null --eye 1,2 2>/dev/null";
  EXPECT_EQ(WEXITSTATUS(std::system(bad.c_str())), 2);
#endif
}

}  // namespace
}  // namespace hlbvh
