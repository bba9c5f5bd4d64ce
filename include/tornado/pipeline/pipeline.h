#pragma once
/// \file pipeline.h
/// `tornadovdb run`: the whole pipeline of a scene in order, each stage writing its own folder
/// under the scene's output folder. A stage whose outputs are complete and were made from the
/// same settings is skipped (its stamp file matches); `force` redoes everything.

#include <algorithm>
#include <string>
#include <vector>

#include "tornado/fit/fit_io.h"
#include "tornado/render/render_sequence.h"
#include "tornado/scene/scene.h"

namespace tornado {

/// Run-time switches that are not part of the scene.
struct RunOptions {
    bool force = false;  ///< redo stages even when their stamp matches
    /// Output frames of the per-frame stages (cache, render, preview), e.g. a farm chunk
    /// "31-40"; "" = all. The analysis stages (segment, fit, extend) always cover the clip.
    std::string frames;
    /// Per-frame stages to run ("plate", "cache", "render", "preview", "compare"); empty = all
    /// the scene enables. The analysis stages before them always run (and skip when up to
    /// date), and the clean plate whenever the cache's deck or the render uses it.
    std::vector<std::string> only;
    /// Run the analysis stages (footage, segment, fit, extend) and ready the per-frame stage
    /// folders (stamps written, frames from other settings removed) without rendering a frame: a
    /// render farm's first job, so the per-frame jobs that follow never race to reset a folder.
    /// The one frame it may bake is the sequence's first, which an auto-framed camera frames on.
    bool prepare = false;
    /// Another run writing the same folder (the whole of it, or frames this run writes): wait
    /// for it to end (true), or refuse at once with BusyError (run --no-wait). See run_lock.h.
    bool wait = true;
    bool wants(const std::string& stage) const {
        return only.empty() || std::find(only.begin(), only.end(), stage) != only.end();
    }
};

/// What a run did and where its outputs are.
struct RunSummary {
    struct Stage {
        std::string name, dir;
        bool skipped = false;
        bool noFrames = false;  ///< a per-frame stage asked for no frame (--prepare): its folder readied only
        double seconds = 0;
    };
    std::vector<Stage> stages;
    std::string footage, silhouettes, fitJson, overlays;
    std::string motionFit;              ///< fit.json, or extend/long.json when extended
    std::string platePattern;           ///< the clean plate, plate/clean.####.exr ("" = none)
    std::string cacheDir, cachePattern; ///< VDB frames
    /// Each enabled volume layer's VDB frames: name, pattern ("deck", "cache/deck.####.vdb").
    std::vector<std::pair<std::string, std::string>> layerPatterns;
    std::string renderPattern, previewPattern, compareDir;
    std::string renderMovie, previewMovie;  ///< aovs.movie: the stages' movies ("" = none)
    std::vector<std::string> compareMovies;  ///< compare.movie: its movies
};

/// Folder of a stage under the output folder ("footage", "segment", "fit", ...).
std::string stageDir(const Scene& scene, const std::string& stage);

/// Runs every stage of `scene`. Claims its output folder first (RunLock: waits for, or refuses,
/// another run writing the same frames), then writes <output>/scene.resolved.json, after
/// removing the temporaries a killed earlier run on this machine left under the output folder.
/// A stage's stamp is trusted only when its outputs are whole (a full clip, every frame file
/// there and readable); anything short is redone with a warning naming it.
RunSummary runScene(const Scene& scene, const RunOptions& options);

/// The output frames `runScene` would give the per-frame stages (cache, render, preview) with
/// these options, without running a stage (a farm splits them into chunks): the extension's
/// 1..N; else the frames of the shot the 3D stages use when the fit on disk is current; else
/// the footage's selected frames (a synthetic clip's from its settings, a real clip's from its
/// header; with a warning unless the clip is one shot), limited by `options.frames`. Frames of
/// the clip outside the shot are refused (InputError naming the shot and --shot).
std::vector<int> plannedFrames(const Scene& scene, const RunOptions& options);

/// A scene's shot as its render stage sees it, from the analysis outputs on disk (fit.json, the
/// segmentation's report and look): what `export` hands to other tools.
struct SceneView {
    /// The render stage's job as `run` sets it up: the cache's files (job.vdb, job.volumes: the
    /// volume layers'), the camera (the matched view, following a handheld clip's camera through
    /// job.viewMotion, or render.camera), the output size, the sky and the sun (from the plate
    /// when the scene says so), the plate (job.plate: the footage). render::frameCamera(job, f,
    /// ...) is frame f's camera.
    render::RenderJob job;
    FitSequence seq;           ///< the shot the 3D stages use (stabilised)
    std::vector<int> frames;   ///< its output frames
    double fps = 24;
    bool matched = false;      ///< the footage's own view (camera.match_footage)
    bool handheld = false;     ///< ... and it follows a moving camera
    std::vector<std::pair<std::string, std::string>> layerPatterns;  ///< as RunSummary's
    std::string fitJson;       ///< the motion fit (fit.json, or extend/long.json)
};

/// The SceneView of `scene`. Throws InputError naming the file when the analysis stages have not
/// run (no fit.json) or the scene renders someone else's VDB (render.vdb).
SceneView sceneView(const Scene& scene);

}  // namespace tornado
