#pragma once
/// \file render_sequence.h
/// `tornadovdb render`: VDB frames -> EXR frames. Checks every option and every input frame
/// before rendering the first one.

#include <map>
#include <optional>
#include <string>
#include <vector>

#include "tornado/core/image.h"
#include "tornado/render/camera.h"
#include "tornado/render/debris.h"
#include "tornado/render/render_options.h"
#include "tornado/render/renderer.h"

namespace tornado {
class Footage;
}

namespace tornado::render {

/// A render request.
struct RenderJob {
    std::string vdb;       ///< one file, or a pattern with a '#' run for the frame ("cache/t.####.vdb")
    std::string frames;    ///< frame spec (with a pattern); "" = every frame found
    int frame = 0;         ///< frame number of a single file (0 = digits before its extension, else 1)
    /// Other volumes rendered with it (the storm's deck, "cache/deck.####.vdb"): one file or a
    /// pattern each, read at every frame (their `density`, or first float grid).
    std::vector<std::string> volumes;
    /// ground.texture plate: the footage (clip or image sequence) and the camera that saw it (the
    /// matched camera, whatever camera renders), at the plate's working width. Frames past the
    /// clip's end use its last. Empty: the procedural ground.
    std::string plate;
    int plateWidth = 480;
    std::optional<CameraOptions> plateCamera;
    /// The matched view following a handheld clip's camera (`run`): output frame f is rendered
    /// through options.camera with viewMotion[f] as its image motion (CameraOptions::imageMotion,
    /// in pixels of an image motionWidth wide; frames not listed: options.camera as it is)...
    std::map<int, Affine2> viewMotion;
    /// ...and its plate is clip frame plateFrames[f] (not listed: f; clamped to the clip), seen
    /// through plateCamera with plateMotion[that clip frame] (the camera that filmed it).
    std::map<int, int> plateFrames;
    std::map<int, Affine2> plateMotion;
    int motionWidth = 0;
    /// The clean plate (`run`'s plate/clean.####.exr, linear, the plate's size), by clip frame:
    /// with it the ground and render.background clean show it in place of the footage (a
    /// frame without one: the footage's ground and, for clean, the sky, with a warning).
    std::string cleanPlate;
    std::string out;       ///< EXR path or pattern ("render/t.####.exr"), or a movie alone ("render/t.mp4")
    RenderOptions options; ///< options.aovs.movie: the movie beside the frames as well ("render/t.mp4")
    double movieFps = 0;   ///< the movie's frame rate; 0 = options.debris.fps (the sequence's)
};

/// What was written.
struct RenderReport {
    std::vector<std::string> outputs;  ///< frame files in order, then the movie
    size_t frames = 0;                 ///< frames rendered
    double seconds = 0;            ///< wall time of the whole job
    double renderSeconds = 0;      ///< time in renderFrame (caches + pixels), summed
};

/// Replaces the first run of '#' in `pattern` with `frame` zero-padded to the run's length.
std::string expandFramePattern(const std::string& pattern, int frame);
/// `base` with `motion` (the reference view -> a frame's view, in pixels of an image
/// `motionWidth` wide: CameraOptions::imageMotion) as its image motion; `base` for the identity.
/// (The render's and the sprite preview's view and plate cameras on a handheld clip.)
CameraOptions movedCamera(const CameraOptions& base, const Affine2& motion, int motionWidth);
/// What an auto-framed camera of `job` frames: the framing of the sequence's first frame on disk
/// (`loaded`, frame f's own, when f is that frame, the camera is placed or the anchor is missing).
BBox3 sequenceFraming(const RenderJob& job, int f, const BBox3& loaded);
/// The camera renderSequence(job) renders output frame f through: the job's camera moved by
/// viewMotion[f] (a handheld clip's matched view), at the output size; `framing` is what an
/// auto-framed one frames (sequenceFraming). The one per-frame camera of the render and `export`.
Camera frameCamera(const RenderJob& job, int f, const BBox3& framing);
/// The multiplier of the main volume's density (medium.wall_optical_depth over the cache's
/// density_scale_hint, from the sequence's first frame on disk, else `vdbPath`'s own, whose
/// loaded hint is `loadedHint`; 1 without a hint): the funnel's extinction per unit of its grid
/// is this times the medium's sigma.
float densityCalibration(const RenderJob& job, const std::string& vdbPath, double loadedHint);
/// The plate of output frame f: the clip's frame f (its first or last past its ends), linear RGB.
/// (The render's ground.texture plate and the sprite preview's.)
ImageF framePlate(Footage& plate, int f);
/// Clip frame `clipFrame`'s clean plate from `pattern` (plate/clean.####.exr), linear RGB; empty
/// when the pattern is empty or the file is not there. Throws InputError naming the file when it
/// is not width x height (the footage's working size). The render's and the sprite preview's.
ImageF readCleanPlate(const std::string& pattern, int clipFrame, int width, int height);
/// Frame f of `job` seen from around the funnel (compare's hero views and turntable): each view
/// is the job's own camera (as placed or auto-framed, without a clip's image motion) turned by
/// `turnDegrees[i]` about the vertical axis through the centre of the frame's volume box
/// (counter-clockwise seen from above), so it keeps the camera's distance and height. The frame's
/// volumes, ground and plate as renderSequence has them, with its density calibration and
/// plate-matched gains (those of the job's own view), at the job's size and samples; no debris
/// (its simulation runs from the sequence's first frame). Throws as renderSequence.
struct TurnedViews {
    BBox3 framing;                    ///< the frame's volume box (the axis is its centre)
    std::vector<Camera> cameras;      ///< per view
    std::vector<Framebuffer> images;  ///< per view
};
TurnedViews renderTurnedViews(const RenderJob& job, int f, const std::vector<double>& turnDegrees);
/// `camera` turned by `degrees` about the vertical axis through (axisX, axisZ), placed (not
/// auto-framed), its look-at point turned alike.
CameraOptions turnedCamera(const Camera& camera, const CameraOptions& options, double degrees, double axisX,
                           double axisZ);
/// Runs the job. Throws UsageError / ResourceError for bad options, InputError naming the frame
/// and file for missing or bad VDBs, OutputError when outputs cannot be written.
RenderReport renderSequence(const RenderJob& job);
/// The debris renderSequence(job) would draw, without rendering: for each of the job's frames,
/// its released particles (simulated from the sequence's first frame on disk, each step in the
/// previous frame's wind, as the renderer does). Empty lists when options.debris.count is 0.
std::vector<std::vector<DebrisParticle>> simulateDebris(const RenderJob& job);

}  // namespace tornado::render
