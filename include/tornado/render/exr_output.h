#pragma once
/// \file exr_output.h
/// Writes a rendered frame: one single-part EXR with half R,G,B,A, float Z and half layers
/// volume.{R,G,B,A}, ground.{R,G,B}, debris.{R,G,B}; standard worldToCamera / worldToNDC and
/// tornado:* provenance attributes; written atomically. Optional sRGB PNG of the beauty.

#include <memory>
#include <string>

#include "tornado/render/camera.h"
#include "tornado/render/renderer.h"

namespace tornado::render {

/// Provenance stored in the EXR header.
struct FrameMetadata {
    int frame = 1;
    int samples = 1;
    uint64_t seed = 0;
    double renderSeconds = 0;
    std::string sourceCache, gridName, mode;
    std::string sampler;  ///< the density representation the frame was rendered from: blocks or nanovdb
};

/// Why the EXR at `path` is not a whole file ("" when it is): it cannot be opened as an EXR, or
/// chunks of its pixels are missing (a file cut short). Reads the header and offset tables only.
std::string exrFileProblem(const std::string& path);

/// Writes `fb` to `path` (temporary name, renamed when complete). Throws OutputError.
void writeFrameExr(const std::string& path, const Framebuffer& fb, const Camera& camera,
                   const FrameMetadata& meta, const AovOptions& aovs);

/// The same for a sequence: keeps the half-float copies of the layers between frames, so a
/// frame's write touches no fresh memory (each new page of the copies would be a fault). One
/// frame at a time.
class ExrWriter {
public:
    ExrWriter();
    ~ExrWriter();
    ExrWriter(const ExrWriter&) = delete;
    ExrWriter& operator=(const ExrWriter&) = delete;
    void write(const std::string& path, const Framebuffer& fb, const Camera& camera, const FrameMetadata& meta,
               const AovOptions& aovs);

private:
    struct Scratch;
    std::unique_ptr<Scratch> scratch_;
};
/// Writes the beauty (sRGB-encoded, alpha dropped) as an 8-bit PNG, atomically.
void writeFramePng(const std::string& path, const Framebuffer& fb);

/// A plate picture (the clean plate, plate/clean.####.exr): linear RGB as half R, G, B, uncompressed,
/// with tornado:frame, written atomically. Throws OutputError naming the file.
void writePlateExr(const std::string& path, const ImageF& linearRgb, int frame);
/// Reads a plate picture (any EXR's R, G, B; a missing channel is 0) as linear RGB. Throws
/// InputError naming the file when it is missing or not a readable EXR.
ImageF readPlateExr(const std::string& path);

}  // namespace tornado::render
