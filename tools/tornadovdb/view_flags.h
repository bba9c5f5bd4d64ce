#pragma once
/// \file view_flags.h
/// The view flags `render` and `preview` share: resolution, camera, sun and sky, ground, and the
/// EXR's layers, PNG and compression. Each add*Flags() adds one group (the commands put their
/// own flags between the groups); applyViewFlags() parses the string-valued ones after CLI11 ran.

#include <string>

#include <CLI/CLI.hpp>

#include "tornado/preview/preview_options.h"
#include "tornado/render/render_options.h"

namespace tornado::cli {

/// View flag values that need parsing after CLI11 has run.
struct ViewFlags {
    std::string res, cameraType = "persp", position, lookAt, up = "0,1,0", sunDir, sunColor, groundTexture = "fields";
    bool noGround = false, noSky = false, noLayers = false;
};

/// --res
void addResolutionFlag(CLI::App& app, ViewFlags& f);
/// --camera, --position, --look-at, --up, --fov, --focal, --ortho-width
void addCameraFlags(CLI::App& app, render::CameraOptions& camera, ViewFlags& f);
/// --sun-dir, --sun-color, --sun-intensity, --sky-ambient, --no-sky
void addSunSkyFlags(CLI::App& app, render::SunOptions& sun, render::SkyOptions& sky, ViewFlags& f);
/// --no-ground, --ground-texture
void addGroundFlags(CLI::App& app, ViewFlags& f);
/// --png, --no-layers, --compression
void addImageFlags(CLI::App& app, render::AovOptions& aovs, ViewFlags& f);

/// Applies the parsed view flags: resolution, projection, an explicit camera (--position with
/// --look-at), sun, ground, sky and layers; throws UsageError naming the flag. A command's own
/// camera flags (render's --footage, preview's --match-footage) apply after, over the camera.
void applyViewFlags(const ViewFlags& f, render::RenderOptions& o);
void applyViewFlags(const ViewFlags& f, preview::PreviewOptions& o);

}  // namespace tornado::cli
