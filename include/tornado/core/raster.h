#pragma once
/// \file raster.h
/// Small drawing helpers for debug pictures (overlays, plots, contact sheets) and a built-in
/// 5x7 bitmap font so pictures can carry labels without a font file.

#include <array>
#include <string>

#include "tornado/core/image.h"

namespace tornado {

using RGB = std::array<float, 3>;

/// Sets pixel (x,y) to `c` blended by `alpha`; ignores pixels outside the image.
void blendPixel(ImageF& img, int x, int y, const RGB& c, float alpha = 1.f);
/// Draws a line (Bresenham) of `thickness` pixels.
void drawLine(ImageF& img, float x0, float y0, float x1, float y1, const RGB& c, int thickness = 1);
/// Fills an axis-aligned rectangle [x0,x1) x [y0,y1).
void fillRect(ImageF& img, int x0, int y0, int x1, int y1, const RGB& c, float alpha = 1.f);
/// Draws text with the built-in 5x7 font at integer `scale`; (x,y) is the top-left corner.
void drawText(ImageF& img, int x, int y, const std::string& text, const RGB& c, int scale = 1);
/// Width in pixels of `text` drawn at `scale`.
int textWidth(const std::string& text, int scale = 1);
/// Draws the outline (boundary pixels) of a mask over an image.
void drawMaskOutline(ImageF& img, const Mask& mask, const RGB& c, int thickness = 1);
/// Converts a mask to a grey RGB image.
ImageF maskToRGB(const Mask& m);

}  // namespace tornado
