#pragma once
/// \file view_flags.h
/// The view flags `render` and `preview` share: resolution, camera, sun and sky, ground and the
/// EXR's layers, PNG and compression. The 1:1 flags come from the option tables (camera, sun,
/// sky, ground, aovs); the ones that set several values (--res, --position with --look-at,
/// --no-sky, --no-ground, --no-layers) are here, applied by applyViewFlags() after CLI11 ran.

#include <string>

#include <CLI/CLI.hpp>

#include "tornado/preview/preview_options.h"
#include "tornado/render/render_options.h"

namespace tornado::cli {

/// View flag values that need parsing after CLI11 has run.
struct ViewFlags {
    std::string res, position, lookAt;
    bool noGround = false, noSky = false, noLayers = false;
};

/// --res, the camera, sun, sky and ground tables' flags, --position/--look-at, --no-sky,
/// --no-ground and --no-layers (the aovs flags come with the render's and preview's tables).
void addViewFlags(CLI::App& app, render::CameraOptions& camera, render::SunOptions& sun, render::SkyOptions& sky,
                  render::GroundOptions& ground, ViewFlags& f);

/// Applies the parsed view flags: resolution, an explicit camera (--position with --look-at),
/// sky, ground and layers; throws UsageError naming the flag. A command's own camera flags
/// (render's --footage, preview's --match-footage) apply after, over the camera.
void applyViewFlags(const ViewFlags& f, render::RenderOptions& o);
void applyViewFlags(const ViewFlags& f, preview::PreviewOptions& o);

}  // namespace tornado::cli
