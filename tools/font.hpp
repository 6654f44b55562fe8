// Digits in a tiny built-in 3x5 bitmap font, for the legends of the pictures.
#pragma once

#include <string>

#include "image.hpp"

namespace hlbvh::render {

inline constexpr int kGlyphWidth = 3, kGlyphHeight = 5;

/// Width in pixels of `text` drawn at `scale` (one glyph column of space between characters).
[[nodiscard]] int text_width(const std::string& text, int scale);

/// Draws the digits of `text` (other characters leave a gap) with the top-left corner at (x, y),
/// each font pixel a scale x scale square.
void draw_text(Image& image, const std::string& text, int x, int y, int scale, Rgb colour);

}  // namespace hlbvh::render
