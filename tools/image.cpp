// The RGB buffer and the PNG writer. libpng reports errors by longjmp: the function that calls
// setjmp holds only plain C objects, and the C++ caller turns its status into an exception.
#include "image.hpp"

#include <png.h>

#include <csetjmp>
#include <cstdio>
#include <string>

#include "hlbvh/errors.hpp"

namespace hlbvh::render {

Image::Image(int width, int height, Rgb fill)
    : width_(width), height_(height), rgb_(static_cast<std::size_t>(width) * height * 3) {
  for (std::size_t i = 0; i < rgb_.size(); i += 3) {
    rgb_[i] = fill.r;
    rgb_[i + 1] = fill.g;
    rgb_[i + 2] = fill.b;
  }
}

Rgb Image::at(int x, int y) const {
  const std::size_t i = (static_cast<std::size_t>(y) * width_ + x) * 3;
  return {rgb_[i], rgb_[i + 1], rgb_[i + 2]};
}

void Image::set(int x, int y, Rgb c) {
  if (x < 0 || y < 0 || x >= width_ || y >= height_) return;
  const std::size_t i = (static_cast<std::size_t>(y) * width_ + x) * 3;
  rgb_[i] = c.r;
  rgb_[i + 1] = c.g;
  rgb_[i + 2] = c.b;
}

void Image::paste(const Image& src, int x0, int y0) {
  for (int y = 0; y < src.height(); ++y) {
    for (int x = 0; x < src.width(); ++x) set(x0 + x, y0 + y, src.at(x, y));
  }
}

namespace {

// 0 on success, 1 when libpng failed (its message is in `err`).
int write_png_c(std::FILE* f, const std::uint8_t* rgb, int width, int height, char* err, std::size_t err_size) {
  png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, nullptr, nullptr, nullptr);
  if (!png) return 1;
  png_infop info = png_create_info_struct(png);
  if (!info) {
    png_destroy_write_struct(&png, nullptr);
    return 1;
  }
  if (setjmp(png_jmpbuf(png))) {
    std::snprintf(err, err_size, "libpng failed while writing");
    png_destroy_write_struct(&png, &info);
    return 1;
  }
  png_init_io(png, f);
  png_set_compression_level(png, 9);
  png_set_IHDR(png, info, static_cast<png_uint_32>(width), static_cast<png_uint_32>(height), 8, PNG_COLOR_TYPE_RGB,
               PNG_INTERLACE_NONE, PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
  png_write_info(png, info);
  for (int y = 0; y < height; ++y) {
    png_write_row(png, const_cast<png_bytep>(rgb + static_cast<std::size_t>(y) * width * 3));
  }
  png_write_end(png, nullptr);
  png_destroy_write_struct(&png, &info);
  return 0;
}

}  // namespace

void write_png(const Image& image, const std::string& path) {
  if (image.width() <= 0 || image.height() <= 0) throw Error("write_png: empty image");
  std::FILE* f = std::fopen(path.c_str(), "wb");
  if (!f) throw Error("cannot open " + path + " for writing");
  char err[128] = "out of memory";
  const int rc = write_png_c(f, image.data(), image.width(), image.height(), err, sizeof err);
  const bool closed = std::fclose(f) == 0;
  if (rc != 0) throw Error(path + ": " + err);
  if (!closed) throw Error("cannot write " + path);
}

}  // namespace hlbvh::render
