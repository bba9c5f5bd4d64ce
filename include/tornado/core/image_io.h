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
/// Writes an 8-bit image (PNG/JPEG/TIFF by extension) from float [0,1], atomically.
void writeImage8(const std::string& path, const ImageF& img);
/// Writes a mask as 8-bit grey, atomically.
void writeMask(const std::string& path, const Mask& mask);

}  // namespace tornado
