// An 8-bit RGB image and its PNG writer (libpng).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace hlbvh::render {

struct Rgb {
  std::uint8_t r, g, b;
  bool operator==(const Rgb&) const = default;
};

/// Row-major, top row first, three bytes per pixel.
class Image {
 public:
  Image() = default;
  Image(int width, int height, Rgb fill);

  [[nodiscard]] int width() const { return width_; }
  [[nodiscard]] int height() const { return height_; }
  [[nodiscard]] Rgb at(int x, int y) const;
  void set(int x, int y, Rgb c);  // ignores pixels outside
  /// Copies `src` with its top-left corner at (x, y).
  void paste(const Image& src, int x, int y);
  [[nodiscard]] const std::uint8_t* data() const { return rgb_.data(); }

 private:
  int width_ = 0, height_ = 0;
  std::vector<std::uint8_t> rgb_;
};

/// Writes the image as an 8-bit RGB PNG. Throws hlbvh::Error when the file cannot be written.
void write_png(const Image& image, const std::string& path);

}  // namespace hlbvh::render
