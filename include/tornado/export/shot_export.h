#pragma once
/// \file shot_export.h
/// `tornadovdb export`: a scene's shot for other tools. The camera of every output frame is the
/// one the render stage renders it through (render::frameCamera over pipeline's SceneView), turned
/// into the conventions Houdini, Nuke and Blender share: a right-handed world in the cache files'
/// axes and metres, the camera looking down its local -Z with +Y up and +X right. The footage's
/// handheld motion is an image-plane similarity after the pinhole (CameraOptions::imageMotion),
/// which is exactly a roll about the view axis, a zoom (focal length) and a shifted principal
/// point (film offset / window translate), so nothing is approximated.

#include <array>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "tornado/core/vec.h"
#include "tornado/pipeline/pipeline.h"

namespace tornado::exporter {

/// One frame's camera.
struct DccCamera {
    int frame = 0;
    /// Camera to world, column vectors (p_world = M (p_camera, 1)), rows listed top to bottom:
    /// columns 0-2 the camera's +X (right), +Y (up), +Z (backwards) axes, column 3 its position.
    std::array<std::array<double, 4>, 4> cameraToWorld{};
    Vec3 position;
    /// Nuke's rot_order ZXY, degrees: R = Ry(ry) Rx(rx) Rz(rz) (z turned first), the rotation
    /// part of cameraToWorld.
    Vec3 rotationZxyDegrees;
    double focalMm = 0, focalPixels = 0;
    /// The principal point in raster pixels (x right, y down from the top-left corner of the
    /// image), and the lens shift that puts it there: the frustum's offset in units of the
    /// image's width, +x right, +y up, so the image's content moves the other way (Blender's
    /// shift_x / shift_y for a landscape image).
    double principalX = 0, principalY = 0, shiftX = 0, shiftY = 0;
    double hFovDegrees = 0, vFovDegrees = 0;  ///< through the principal point, both edges alike
};

/// The shot: every output frame's camera, the image and the film back.
struct ShotCameras {
    int width = 0, height = 0;
    double apertureMm[2] = {36, 0};  ///< horizontal (render.camera.film_width_mm), vertical (by the aspect)
    std::vector<DccCamera> frames;
};

/// The cameras of `view`'s frames in the cache files' axes (`upZ`: the cache was written Z-up,
/// (x, y, z) -> (x, -z, y), as `cache --up z` writes its voxels). Throws InputError for an
/// orthographic camera (no DCC camera file carries one alike).
ShotCameras shotCameras(const SceneView& view, bool upZ);

/// What to write (at least one), where.
struct ExportJob {
    std::string outDir;
    bool blender = false, chan = false, json = false;
    /// Run Blender on the script to save the .blend (when a `blender` is on the PATH, or
    /// TORNADO_BLENDER names one); false writes the script alone.
    bool runBlender = true;
};

struct ExportReport {
    std::vector<std::string> outputs;
    bool plainCamera = false;   ///< the scene had no footage camera
    bool blendSkipped = false;  ///< no Blender found: the script alone
    double seconds = 0;
};

/// The shot document `--json` writes and the Blender script reads (format "tornadovdb-shot" 1).
/// `upZ`: the cache's files are Z-up (`cameras` in their axes), else Y-up.
nlohmann::json shotJson(const Scene& scene, const SceneView& view, const ShotCameras& cameras, bool upZ);
/// Nuke's .chan: one line per frame, `frame tx ty tz rx ry rz vfov` (degrees, ZXY).
std::string chanText(const ShotCameras& cameras);
/// The lens beside the .chan: `frame focal_mm haperture_mm vaperture_mm win_translate_x win_translate_y`,
/// the window translate in screen units (the aperture's width spans 2, the same unit up), the
/// way the image's content moves: -2 x the lens shift.
std::string lensText(const ShotCameras& cameras);

/// Checks that every frame's cache files are there and whole (InputError naming the first that
/// is not: nothing is written then), then writes each asked-for output under a temporary name,
/// renamed when complete: DIR/camera.chan and DIR/camera.lens.txt, DIR/shot.json,
/// DIR/shot_blender.py (and DIR/shot.blend, saved by Blender).
ExportReport exportShot(const Scene& scene, const ExportJob& job);

}  // namespace tornado::exporter
