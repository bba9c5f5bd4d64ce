#pragma once
/// \file image_io.h
/// Image files through OpenImageIO. Writes go through AtomicFile: a finished name always holds
/// a complete image.

#include <string>

#include "tornado/core/image.h"

namespace tornado {

/// Reads any image OIIO reads, as float RGB (grey is expanded, alpha dropped), values in [0,1].
/// Throws InputError naming the file when it is missing or unreadable.
ImageF readImageRGB(const std::string& path);
/// Reads a single-channel mask (first channel, > 127 = inside -> 255). Throws InputError.
Mask readMask(const std::string& path);
/// PNG's zlib level for the per-frame pictures written by the hundred (silhouettes, models,
/// overlays): fast, and their flat areas still compress well.
inline constexpr int kFastPngLevel = 1;

/// Writes an 8-bit image (PNG/JPEG/TIFF by extension) from float [0,1], atomically.
/// `pngLevel` 0-9 sets a PNG's zlib level (-1: the default, 6).
void writeImage8(const std::string& path, const ImageF& img, int pngLevel = -1);
/// Writes a mask as 8-bit grey, atomically (`pngLevel` as for writeImage8; with a level given,
/// no PNG row filter).
void writeMask(const std::string& path, const Mask& mask, int pngLevel = -1);

}  // namespace tornado
