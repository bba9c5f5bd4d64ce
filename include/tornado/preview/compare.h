#pragma once
/// \file compare.h
/// `tornadovdb compare`: the preview-vs-render check users run before committing to a full
/// render. For chosen frames: RMSE, PSNR, SSIM, IoU of the alpha masks and each image's render
/// time (EXR metadata); side-by-side and difference images; the paper's Fig. 6 contact sheet;
/// a summary in Markdown and JSON. With footage + silhouettes, also the IoU of each image's alpha
/// against the input silhouette (how well the 3D result reprojects onto the video) and how much
/// each image looks like the footage frame (look_metrics.h: CIE-Lab distances inside the funnel,
/// in the storm base above it with the image's alpha there, on the ground below its foot, and the
/// correlation of the per-row luminance inside it), at the silhouette's (the fit's working) size.
/// Every input is read and checked before the first output is written; outputs are atomic. The
/// movies (CompareJob::movie: input | render and preview | render over the whole sequence) are
/// written last.

#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "tornado/core/image.h"
#include "tornado/preview/look_metrics.h"
#include "tornado/render/render_sequence.h"

namespace tornado::preview {

/// A rendered frame read back from an EXR written by `render` or `preview`.
struct RenderedFrame {
    std::string path;
    int frame = 0;
    ImageF rgb;                 ///< linear beauty RGB
    ImageF alpha;               ///< volume.A when present (the tornado's own opacity), else A, else 1
    std::string alphaChannel;   ///< which channel `alpha` came from
    /// The funnel's opacity as seen: funnel.A (its matte, held out by the deck in front of it) when
    /// the render has other volumes (the deck, which covers the sky above the funnel), else
    /// `alpha`. What is measured against the silhouette.
    ImageF funnelAlpha;
    double renderSeconds = -1;  ///< tornado:renderSeconds (-1 when absent)
    std::string mode;           ///< tornado:volumeMode ("" when absent)
    std::vector<float> worldToCamera;  ///< 16 values, empty when absent
    std::vector<float> worldToNDC;     ///< 16 values, empty when absent
};

/// The pinhole an EXR's worldToCamera and worldToNDC describe (placed at its eye, looking along
/// its view axis, its horizontal field of view; a clip's image motion is not recovered). Throws
/// InputError naming the file when the matrices are missing or not a perspective view.
render::CameraOptions cameraOfRenderedFrame(const RenderedFrame& frame);

/// Reads `path` as the EXR of `frame` (frame only names it in messages). Throws InputError
/// naming the file and frame when it is missing, unreadable or has no R, G, B channels.
RenderedFrame readRenderedFrame(const std::string& path, int frame);

/// Encodes the beauty of the EXRs `frames` of `exrPattern` (as `render` or `preview` wrote them)
/// as the H.264 movie `moviePath`, sRGB as the PNGs (core/movie_writer.h): a sequence's movie
/// made from its frames on disk (a resumed or farmed run). Throws InputError for a missing or
/// unreadable frame, OutputError when the movie cannot be written (nothing is left then).
void writeExrSequenceMovie(const std::string& exrPattern, const std::vector<int>& frames,
                           const std::string& moviePath, double fps, int crf);

/// A comparison request.
struct CompareJob {
    std::string preview;      ///< EXR pattern of the preview ("p/tornado.####.exr")
    std::string render;       ///< EXR pattern of the volume render
    std::string frames;       ///< frame spec ("1,12,24"); required
    std::string out;          ///< output folder
    std::string footage;      ///< optional clip (input-frame row)
    std::string silhouettes;  ///< optional folder of silhouette.####.png
    std::string fit;          ///< optional fit.json (fitted-model row)
    float alphaThreshold = 0.5f;  ///< alpha > this is "inside" for the IoUs
    int panelWidth = 240;     ///< contact-sheet panel width (pixels)
    /// Also the movies, over every frame both sequences have (not only `frames`), at the EXRs'
    /// size: DIR/preview_vs_render.mp4 (preview | render) and, with footage, DIR/input_vs_render.mp4
    /// (the input frame, scaled to the render's height, | render). H.264 through ffmpeg
    /// (core/movie_writer.h), at the fit's frame rate (else the footage's, else 24 fps).
    bool movie = false;
    /// The render job that made `render` (its cache, other volumes, plate and options): with it,
    /// each compared frame is also rendered from `heroTurns` degrees round the funnel
    /// (render::renderTurnedViews: the job's camera turned about the funnel's axis, keeping its
    /// distance and height) at max(heroSamples, the job's samples) samples, as rows of the
    /// contact sheet, DIR/hero_DDD.####.png, and the detail figures (measureDetail) of every view
    /// beside the footage's.
    std::optional<render::RenderJob> heroRender;
    /// The hero views turn the camera of the render's EXR of each frame (cameraOfRenderedFrame)
    /// at its size, in place of heroRender's (`compare --vdb`).
    bool heroCameraFromRender = false;
    std::vector<double> heroTurns{45, 90};
    int heroSamples = 16;
    /// With heroRender: DIR/turntable.mp4, the middle compared frame seen from turntableFrames
    /// views a full turn round the funnel (the job's samples), at the fit's frame rate.
    bool turntable = false;
    int turntableFrames = 48;
};

/// One hero view of a frame.
struct HeroView {
    double turnDegrees = 0;
    DetailFigures detail;
    std::string image;  ///< the PNG written
};

/// The figures of one frame.
struct FrameComparison {
    int frame = 0;
    int width = 0, height = 0;
    double rmse = 0, psnr = 0, ssim = 0, alphaIoU = 0;
    double previewSeconds = -1, renderSeconds = -1;  ///< -1 = not in the EXR header
    double previewSilhouetteIoU = -1, renderSilhouetteIoU = -1;  ///< -1 = no silhouette
    bool camerasMatch = true;  ///< worldToCamera of both headers agree (or one is absent)
    bool looked = false;       ///< footage and silhouette given (and of the images' aspect): the look figures below
    LookFigures previewLook, renderLook;
    /// Detail figures (look_metrics.h measureDetail) of the footage frame over its silhouette and
    /// of the render over its funnel matte (both only with footage and silhouettes), and of each
    /// hero view over its own funnel matte.
    DetailFigures footageDetail, renderDetail;
    std::vector<HeroView> heroes;
    std::string sideBySide, difference;  ///< files written
};

/// What runCompare wrote.
struct CompareReport {
    std::vector<FrameComparison> frames;
    std::string contactSheet, summaryMarkdown, summaryJson;
    std::vector<std::string> movies;  ///< the movies written (job.movie)
    int movieFrames = 0;              ///< frames in each movie
    std::string turntable;            ///< the turntable movie written ("" = none)
    int turntableFrames = 0;
};

/// Runs the comparison. Throws UsageError for a bad request, InputError (file, frame, found vs
/// expected) for missing frames or images of different sizes, OutputError when DIR is not writable.
CompareReport runCompare(const CompareJob& job);

/// The summary as JSON ("format": "tornadovdb-compare", "version": 1) and as a Markdown table.
nlohmann::json compareJson(const CompareJob& job, const CompareReport& report);
std::string compareMarkdown(const CompareJob& job, const CompareReport& report);

}  // namespace tornado::preview
