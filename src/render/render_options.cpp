#include "tornado/render/render_options.h"

#include <algorithm>
#include <cmath>
#include <iterator>
#include <cstdio>
#include <sstream>

#include "tornado/core/error.h"

namespace tornado::render {
namespace {

bool finite3(const Vec3f& v) { return std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z); }
bool nonNegative3(const Vec3f& v) { return finite3(v) && v.x >= 0 && v.y >= 0 && v.z >= 0; }

void checkCamera(const CameraOptions& c, std::vector<std::string>& e) {
    if (c.projection == Projection::Perspective && c.focalLengthMm <= 0 &&
        !(c.fovDegrees > 0 && c.fovDegrees < 179))
        e.push_back("camera fov " + std::to_string(c.fovDegrees) + " degrees is outside (0, 179)");
    if (c.focalLengthMm < 0 || c.filmWidthMm <= 0) e.push_back("camera focal length and film width must be > 0");
    if (c.orthoWidthMeters < 0) e.push_back("camera ortho width must be >= 0 m");
    if (!c.autoFrame) {
        if (length(c.lookAt - c.position) <= 0) e.push_back("camera position equals look-at point");
        if (length(cross(normalize(c.lookAt - c.position), normalize(c.up))) < 1e-6)
            e.push_back("camera up vector is parallel to the view direction");
    }
}

void checkMedium(const MediumOptions& m, std::vector<std::string>& e) {
    if (!nonNegative3(m.sigmaS) || !nonNegative3(m.sigmaA))
        e.push_back("sigma_s and sigma_a must be finite and >= 0 (1/m)");
    if (!(m.densityScale >= 0) || !std::isfinite(m.densityScale)) e.push_back("density scale must be >= 0");
    if (!(m.g > -1 && m.g < 1)) e.push_back("phase asymmetry g " + std::to_string(m.g) + " is outside (-1, 1)");
    if (m.multiScatterOctaves < 1 || m.multiScatterOctaves > 8)
        e.push_back("multiple-scattering octaves " + std::to_string(m.multiScatterOctaves) + " outside [1, 8]");
    if (!(m.stepVoxels >= 0.05f && m.stepVoxels <= 16))
        e.push_back("step " + std::to_string(m.stepVoxels) + " voxels is outside [0.05, 16]");
    if (!(m.shadowStepVoxels >= 0.05f && m.shadowStepVoxels <= 32))
        e.push_back("shadow step " + std::to_string(m.shadowStepVoxels) + " voxels is outside [0.05, 32]");
    if (!(m.cacheVoxels >= 0.25f && m.cacheVoxels <= 16))
        e.push_back("cache cell " + std::to_string(m.cacheVoxels) + " voxels is outside [0.25, 16]");
    if (!(m.transmittanceCutoff >= 0 && m.transmittanceCutoff < 0.5f))
        e.push_back("transmittance cutoff must be in [0, 0.5)");
}

}  // namespace

std::vector<std::string> RenderOptions::validate() const {
    std::vector<std::string> e;
    if (width < 1 || height < 1 || width > 16384 || height > 16384)
        e.push_back("resolution " + std::to_string(width) + "x" + std::to_string(height) +
                    " is outside 1x1 .. 16384x16384" +
                    (width > 16384 || height > 16384
                         ? " (it would need about " + std::to_string(int64_t(estimateBytes() / 1e9)) + " GB)"
                         : std::string()));
    if (samples < 1 || samples > 65536)
        e.push_back("samples " + std::to_string(samples) + " per pixel is outside [1, 65536]");
    if (seed > 2147483647ULL)  // the EXR header stores it as an int (tornado:seed), as tornado:samples
        e.push_back("seed " + std::to_string(seed) + " is outside [0, 2147483647]");
    if (tileSize != 16 && tileSize != 32) e.push_back("tile size must be 16 or 32");
    static const char* kCompressions[] = {"none", "rle", "zips", "zip", "piz", "pxr24", "b44", "b44a", "dwaa", "dwab"};
    if (std::find(std::begin(kCompressions), std::end(kCompressions), aovs.compression) == std::end(kCompressions))
        e.push_back("EXR compression '" + aovs.compression +
                    "' is not one of: none, rle, zips, zip, piz, pxr24, b44, b44a, dwaa, dwab");
    if (aovs.zipLevel < 1 || aovs.zipLevel > 9)
        e.push_back("EXR zip level " + std::to_string(aovs.zipLevel) + " is outside [1, 9]");
    checkCamera(camera, e);
    checkMedium(medium, e);
    if (length(sun.direction) <= 0) e.push_back("sun direction must not be zero");
    if (!nonNegative3(sun.color) || !(sun.intensity >= 0)) e.push_back("sun colour and intensity must be >= 0");
    if (!nonNegative3(sky.zenith) || !nonNegative3(sky.horizon) || !(sky.ambient >= 0))
        e.push_back("sky colours and ambient must be >= 0");
    if (!(ground.tileMeters > 0)) e.push_back("ground tile size must be > 0 m");
    if (debris.count < 0 || debris.count > 100000)
        e.push_back("debris count " + std::to_string(debris.count) + " is outside [0, 100000]");
    if (debris.count == 0 && !debris.objFiles.empty())
        e.push_back("debris meshes given (--debris-obj " + debris.objFiles.front() +
                    ") but the debris count is 0, so none would be drawn: give --debris N");
    if (!(debris.sizeMeters > 0) || !(debris.dragSeconds > 0) || !(debris.fps > 0) || debris.substeps < 1)
        e.push_back("debris size, drag time, fps must be > 0 and substeps >= 1");
    if (!(debris.dragSpread >= 0 && debris.dragSpread <= 3) || !(debris.turbulence >= 0 && debris.turbulence <= 3) ||
        !(debris.gustSeconds > 0) || !(debris.friction >= 0 && debris.friction <= 10))
        e.push_back("debris drag spread and turbulence must be in [0, 3], gust time > 0, friction in [0, 10]");
    return e;
}

double RenderOptions::estimateBytes() const {
    // Film: beauty RGBA + 3 layer RGB + volume alpha + Z as floats, plus the packed output copy.
    const double pixels = double(width) * double(height);
    const double film = pixels * (4 + 9 + 1 + 1) * 4.0 * 2.0;
    // The transmittance caches are capped at 8 M cells each (sun and zenith).
    const double cache = 2.0 * 8.0e6 * 4.0;
    return film + cache;
}

void RenderOptions::check() const {
    const std::vector<std::string> problems = validate();
    if (!problems.empty()) {
        std::string msg = "invalid render options:";
        for (const std::string& p : problems) msg += "\n  - " + p;
        throw UsageError(msg);
    }
    const double bytes = estimateBytes();
    if (bytes > memoryBudgetBytes) {
        throw ResourceError(overBudgetMessage("a " + std::to_string(width) + "x" + std::to_string(height) + " render",
                                              bytes, memoryBudgetBytes, " for its film and caches"));
    }
}

void parseResolution(const std::string& text, int& width, int& height) {
    const size_t x = text.find_first_of("xX");
    char* end = nullptr;
    if (x == std::string::npos) throw UsageError("resolution '" + text + "' is not WxH (e.g. 960x540)");
    const long w = std::strtol(text.c_str(), &end, 10);
    if (end != text.c_str() + x) throw UsageError("resolution '" + text + "' is not WxH (e.g. 960x540)");
    const long h = std::strtol(text.c_str() + x + 1, &end, 10);
    if (*end != '\0' || end == text.c_str() + x + 1)
        throw UsageError("resolution '" + text + "' is not WxH (e.g. 960x540)");
    if (w < 1 || h < 1 || w > 1000000 || h > 1000000)
        throw UsageError("resolution '" + text + "' must be positive");
    width = int(w);
    height = int(h);
}

Vec3 parseVec3(const std::string& text, const std::string& what) {
    std::istringstream is(text);
    double v[3];
    char c1 = 0, c2 = 0;
    if (!(is >> v[0] >> c1 >> v[1] >> c2 >> v[2]) || c1 != ',' || c2 != ',' || !is.eof() ||
        !std::isfinite(v[0]) || !std::isfinite(v[1]) || !std::isfinite(v[2]))
        throw UsageError(what + " '" + text + "' is not x,y,z");
    return {v[0], v[1], v[2]};
}

GroundTexture parseGroundTexture(const std::string& name) {
    if (name == "solid") return GroundTexture::Solid;
    if (name == "checker") return GroundTexture::Checker;
    if (name == "fields") return GroundTexture::Fields;
    throw UsageError("ground texture '" + name + "' is not one of: solid, checker, fields");
}

VolumeUp parseVolumeUp(const std::string& name) {
    if (name == "auto") return VolumeUp::Auto;
    if (name == "y") return VolumeUp::Y;
    if (name == "z") return VolumeUp::Z;
    throw UsageError("up axis '" + name + "' is not one of: auto, y, z");
}

}  // namespace tornado::render
