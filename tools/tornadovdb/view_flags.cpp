// The camera/sun/sky/ground/image flags shared by `render` and `preview`.
#include "view_flags.h"

#include "tornado/core/error.h"

namespace tornado::cli {

using namespace ::tornado::render;

void addResolutionFlag(CLI::App& app, ViewFlags& f) {
    app.add_option("--res", f.res, "resolution WxH (default 960x540)");
}

void addCameraFlags(CLI::App& app, CameraOptions& c, ViewFlags& f) {
    app.add_option("--camera", f.cameraType, "persp or ortho")->capture_default_str();
    app.add_option("--position", f.position, "camera position x,y,z (m); with --look-at");
    app.add_option("--look-at", f.lookAt, "camera target x,y,z (m)");
    app.add_option("--up", f.up, "camera up vector")->capture_default_str();
    app.add_option("--fov", c.fovDegrees, "horizontal field of view (degrees)")->capture_default_str();
    app.add_option("--focal", c.focalLengthMm, "focal length (mm, 36 mm film) instead of --fov");
    app.add_option("--ortho-width", c.orthoWidthMeters, "orthographic frame width (m)");
}

void addSunSkyFlags(CLI::App& app, SunOptions& sun, SkyOptions& sky, ViewFlags& f) {
    app.add_option("--sun-dir", f.sunDir, "direction toward the sun x,y,z (default 0.3,0.3,0)");
    app.add_option("--sun-color", f.sunColor, "sun colour r,g,b (linear)");
    app.add_option("--sun-intensity", sun.intensity, "sun irradiance scale")->capture_default_str();
    app.add_option("--sky-ambient", sky.ambient, "sky ambient scale")->capture_default_str();
    app.add_flag("--no-sky", f.noSky, "transparent background and no sky light");
}

void addGroundFlags(CLI::App& app, ViewFlags& f) {
    app.add_flag("--no-ground", f.noGround, "no ground plane");
    app.add_option("--ground-texture", f.groundTexture, "solid, checker or fields")->capture_default_str();
}

void addImageFlags(CLI::App& app, AovOptions& aovs, ViewFlags& f) {
    app.add_flag("--png", aovs.png, "also write an sRGB PNG beside each EXR");
    app.add_flag("--no-layers", f.noLayers, "beauty and Z only");
    app.add_option("--compression", aovs.compression, "EXR compression (zip, piz, dwab, none)")->capture_default_str();
    app.add_option("--zip-level", aovs.zipLevel, "zlib level for zip/zips: 1 fastest .. 9 smallest")->capture_default_str();
}

namespace {

// RenderOptions and PreviewOptions hold the view under the same names.
template <class Options>
void applyView(const ViewFlags& f, Options& o) {
    if (!f.res.empty()) parseResolution(f.res, o.width, o.height);
    CameraOptions& c = o.camera;
    if (f.cameraType != "persp" && f.cameraType != "ortho")
        throw UsageError("--camera '" + f.cameraType + "' is not one of: persp, ortho");
    c.projection = f.cameraType == "ortho" ? Projection::Orthographic : Projection::Perspective;
    if (!f.position.empty() || !f.lookAt.empty()) {
        if (f.position.empty() || f.lookAt.empty()) throw UsageError("--position and --look-at go together");
        c.autoFrame = false;
        c.position = parseVec3(f.position, "--position");
        c.lookAt = parseVec3(f.lookAt, "--look-at");
        c.up = parseVec3(f.up, "--up");
    }
    if (!f.sunDir.empty()) o.sun.direction = parseVec3(f.sunDir, "--sun-dir");
    if (!f.sunColor.empty()) o.sun.color = Vec3f(parseVec3(f.sunColor, "--sun-color"));
    o.ground.enabled = !f.noGround;
    o.ground.texture = parseGroundTexture(f.groundTexture);
    if (f.noSky) {
        o.sky.visible = false;
        o.sky.ambient = 0;
    }
    o.aovs.layers = !f.noLayers;
}

}  // namespace

void applyViewFlags(const ViewFlags& f, RenderOptions& o) { applyView(f, o); }
void applyViewFlags(const ViewFlags& f, preview::PreviewOptions& o) { applyView(f, o); }

}  // namespace tornado::cli
