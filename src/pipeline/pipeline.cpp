#include "tornado/pipeline/pipeline.h"

#include <algorithm>
#include <chrono>
#include <iterator>
#include <filesystem>
#include <fstream>

#include "tornado/core/atomic_file.h"
#include "tornado/core/error.h"
#include "tornado/core/image_io.h"
#include "tornado/core/log.h"
#include "tornado/fit/fit_clip.h"
#include "tornado/core/frame_range.h"
#include "tornado/footage/footage.h"
#include "tornado/motion/video_texture.h"
#include "tornado/preview/compare.h"
#include "tornado/preview/preview_sequence.h"
#include "tornado/render/camera.h"
#include "tornado/render/render_sequence.h"
#include "tornado/shape/shape_export.h"
#include "tornado/vdb/vdb_cache.h"

namespace fs = std::filesystem;
using nlohmann::json;

namespace tornado {

namespace {

constexpr const char* kStampName = ".stage.json";

/// A stage's stamp: the settings and inputs it was made from, written after all its outputs.
bool stampMatches(const std::string& dir, const json& stamp) {
    const fs::path p = fs::path(dir) / kStampName;
    std::error_code ec;
    if (!fs::exists(p, ec)) return false;
    try {
        return json::parse(readTextFile(p.string())) == stamp;
    } catch (const std::exception&) {
        return false;  // a damaged stamp means "redo", never an error
    }
}

void writeStamp(const std::string& dir, const json& stamp) {
    writeTextFileAtomic((fs::path(dir) / kStampName).string(), stamp.dump(2) + "\n");
}

void clearStamp(const std::string& dir) {
    std::error_code ec;
    fs::remove(fs::path(dir) / kStampName, ec);
}

/// File identity for stamps: path, size and modification time (cheap, catches replaced clips).
json fileIdentity(const std::string& path) {
    std::error_code ec;
    const auto size = fs::file_size(path, ec);
    const auto time = fs::last_write_time(path, ec).time_since_epoch().count();
    return {{"path", fs::absolute(path).lexically_normal().string()}, {"size", ec ? 0 : size}, {"mtime", time}};
}

/// The files a per-frame stage writes for each frame, `<dir>/<prefix>.####.<ext>`: the frame's
/// main output first, then what is written after it (a PNG beside the EXR, a NanoVDB beside the
/// VDB, the funnel mesh). A frame is done only when all of them exist, so a run killed between
/// two of a frame's files redoes that frame.
struct FrameFile {
    std::string prefix, ext;
};

/// Per-frame stages: a stamp that does not match means the frames on disk came from other
/// settings, so they are removed before any new frame is written. Frames are written
/// atomically, so every frame file present afterwards is complete and current.
void startFrameStage(const std::string& dir, const json& stamp, const std::vector<FrameFile>& files, bool force) {
    ensureOutputDir(dir);
    if (!force && stampMatches(dir, stamp)) return;
    std::error_code ec;
    for (const auto& e : fs::directory_iterator(dir, ec)) {
        const std::string name = e.path().filename().string();
        for (const FrameFile& f : files)
            if (name.rfind(f.prefix + ".", 0) == 0 && e.path().extension() == "." + f.ext) fs::remove(e.path(), ec);
    }
    writeStamp(dir, stamp);
}

/// Frame numbers of `all` with any of their files missing, as a frame spec ("" when none).
std::string missingFrames(const std::vector<int>& all, const std::string& dir, const std::vector<FrameFile>& files) {
    std::string spec;
    for (int f : all) {
        const bool missing = std::any_of(files.begin(), files.end(), [&](const FrameFile& ff) {
            return !fs::exists(framePath(dir, ff.prefix, f, ff.ext));
        });
        if (missing) spec += (spec.empty() ? "" : ",") + std::to_string(f);
    }
    return spec;
}

/// True when `path` (a control_points.json) lists every frame of `frames`. A run killed after a
/// call's last mesh but before the file was rebuilt leaves every frame done and the file missing
/// or short of those frames.
bool controlPointsList(const fs::path& path, const std::vector<int>& frames) {
    std::ifstream in(path);
    if (!in) return false;
    const json j = json::parse(in, nullptr, false);
    if (j.is_discarded() || !j.contains("frames") || !j["frames"].is_array()) return false;
    std::vector<int> listed;
    for (const json& f : j["frames"])
        if (f.contains("frame") && f["frame"].is_number_integer()) listed.push_back(f["frame"].get<int>());
    std::sort(listed.begin(), listed.end());
    return std::all_of(frames.begin(), frames.end(),
                       [&](int f) { return std::binary_search(listed.begin(), listed.end(), f); });
}

/// An EXR stage's files: the EXR, and the PNG written after it when asked for.
std::vector<FrameFile> exrFiles(const render::AovOptions& aovs) {
    std::vector<FrameFile> files{{"tornado", "exr"}};
    if (aovs.png) files.push_back({"tornado", "png"});
    return files;
}

/// The frames of `all` (ascending) that `spec` selects ("" = all of them): a farm chunk or a
/// --frames range, checked against the sequence's first and last frame.
std::vector<int> selectFrames(const std::vector<int>& all, const std::string& spec, const std::string& what) {
    if (spec.empty() || all.empty()) return all;
    const std::vector<int> wanted = parseFrameSpec(spec, all.back(), what, all.front());
    std::vector<int> out;
    std::set_intersection(all.begin(), all.end(), wanted.begin(), wanted.end(), std::back_inserter(out));
    return out;
}

using Clock = std::chrono::steady_clock;
double since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

}  // namespace

namespace {

/// Render, preview and compare: per-frame EXR stages over the cache's frames, then the report.
void runViewStages(const Scene& scene, const RunOptions& options, const json& sceneJson, const json& cacheStamp,
                   const FitSequence& seq, const std::vector<int>& frames, RunSummary& summary) {
    const bool extended = scene.extendFrames > 0;
    const json view = {{"camera", sceneJson["camera"]}, {"sun", sceneJson["sun"]}, {"sky", sceneJson["sky"]},
                       {"ground", sceneJson["ground"]}};
    json renderStamp, previewStamp;
    render::RenderOptions renderOptions = scene.render;
    preview::PreviewOptions previewOptions = scene.preview;
    if (scene.matchFootageCamera) {
        // The fit's own view: frontal orthographic at its scale, ground at the first bottom row.
        const double mpp = metersPerPixelFor(seq, scene.cache.shape);
        const render::CameraOptions cam =
            render::footageCamera(seq.imageWidth, seq.imageHeight, mpp, seq.frames.front().params.y);
        renderOptions.camera = previewOptions.camera = cam;
        renderOptions.width = previewOptions.width = seq.imageWidth;
        renderOptions.height = previewOptions.height = seq.imageHeight;
    }
    if (scene.renderEnabled && options.wants("render") && !summary.cachePattern.empty()) {
        const std::string dir = stageDir(scene, "render");
        renderStamp = {{"stage", "render"}, {"cache", cacheStamp}, {"view", view}, {"settings", sceneJson["render"]}};
        RunSummary::Stage st{"render", dir};
        const auto t0 = Clock::now();
        const std::vector<FrameFile> files = exrFiles(renderOptions.aovs);
        startFrameStage(dir, renderStamp, files, options.force);
        render::RenderJob job;
        job.vdb = summary.cachePattern;
        job.out = (fs::path(dir) / "tornado.####.exr").string();
        job.options = renderOptions;
        job.frames = missingFrames(frames, dir, files);
        if (job.frames.empty()) st.skipped = true;
        else render::renderSequence(job);
        st.seconds = since(t0);
        summary.stages.push_back(st);
        summary.renderPattern = job.out;
    }
    if (scene.previewEnabled && options.wants("preview")) {
        const std::string dir = stageDir(scene, "preview");
        previewStamp = {{"stage", "preview"}, {"fit", cacheStamp["input"]}, {"view", view},
                        {"shape", cacheStamp["settings"]}, {"settings", sceneJson["preview"]}};
        RunSummary::Stage st{"preview", dir};
        const auto t0 = Clock::now();
        preview::PreviewOptions p = previewOptions;
        const std::vector<FrameFile> files = exrFiles(p.aovs);
        startFrameStage(dir, previewStamp, files, options.force);
        p.fitPath = summary.motionFit;
        p.out = (fs::path(dir) / "tornado.####.exr").string();
        // Footage colours need footage frames: an extended sequence runs past the clip.
        if (scene.previewColourFromFootage && !extended) p.colour.footagePath = scene.footagePath;
        p.frames = missingFrames(frames, dir, files);
        if (p.frames.empty()) st.skipped = true;
        else preview::runPreview(p);
        st.seconds = since(t0);
        summary.stages.push_back(st);
        summary.previewPattern = p.out;
    }
    if (scene.compareEnabled && scene.renderEnabled && scene.previewEnabled && !frames.empty() &&
        options.wants("compare") && !summary.renderPattern.empty() && !summary.previewPattern.empty()) {
        const std::string dir = stageDir(scene, "compare");
        std::string chosen = scene.compareFrames;
        if (chosen.empty()) {
            std::vector<int> pick{frames.front(), frames[frames.size() / 2], frames.back()};
            pick.erase(std::unique(pick.begin(), pick.end()), pick.end());
            for (int f : pick) chosen += (chosen.empty() ? "" : ",") + std::to_string(f);
        }
        const json stamp = {{"stage", "compare"}, {"render", renderStamp}, {"preview", previewStamp}, {"frames", chosen}};
        RunSummary::Stage st{"compare", dir};
        const auto t0 = Clock::now();
        if (!options.force && stampMatches(dir, stamp)) {
            st.skipped = true;
        } else {
            ensureOutputDir(dir);
            clearStamp(dir);
            preview::CompareJob job;
            job.preview = summary.previewPattern;
            job.render = summary.renderPattern;
            job.frames = chosen;
            job.out = dir;
            job.fit = summary.motionFit;
            if (!extended) {
                job.footage = scene.footagePath;
                job.silhouettes = summary.silhouettes;
            }
            preview::runCompare(job);
            writeStamp(dir, stamp);
        }
        st.seconds = since(t0);
        summary.stages.push_back(st);
        summary.compareDir = dir;
    }
}

}  // namespace

std::string stageDir(const Scene& scene, const std::string& stage) {
    return (fs::path(scene.outputDir) / stage).string();
}

namespace {

/// A scene that renders an existing VDB (render.vdb): no footage, no analysis, one render stage.
RunSummary renderExistingVdb(const Scene& scene, const RunOptions& options) {
    RunSummary summary;
    const std::string dir = stageDir(scene, "render");
    RunSummary::Stage st{"render", dir};
    const auto t0 = Clock::now();
    ensureOutputDir(dir);
    render::RenderJob job;
    job.vdb = scene.renderVdb;
    job.frames = options.frames.empty() ? scene.renderFrames : options.frames;
    const bool pattern = job.vdb.find('#') != std::string::npos;
    job.out = (fs::path(dir) / (pattern ? "render.####.exr" : "render.exr")).string();
    job.options = scene.render;
    render::renderSequence(job);
    st.seconds = since(t0);
    summary.stages.push_back(st);
    summary.renderPattern = job.out;
    return summary;
}

}  // namespace

std::vector<int> plannedFrames(const Scene& scene, const RunOptions& options) {
    std::vector<int> frames;
    if (!scene.renderVdb.empty()) {
        const std::string spec = options.frames.empty() ? scene.renderFrames : options.frames;
        if (spec.empty() || spec == "all")
            throw UsageError("the frames of a render.vdb scene cannot be planned: set render.frames or give --frames");
        return parseFrameSpec(spec, 1 << 30, "render.vdb");
    }
    if (scene.extendFrames > 0) {
        for (int f = 1; f <= scene.extendFrames; ++f) frames.push_back(f);
    } else if (scene.synthetic) {  // made (again, if its settings changed) by the footage stage
        frames = parseFrameSpec(scene.footage.frames, scene.synthetic->frames, scene.footagePath);
    } else {
        frames = Footage(scene.footagePath, scene.footage).frameNumbers();
    }
    return selectFrames(frames, options.frames, "the scene's output frames");
}

RunSummary runScene(const Scene& scene, const RunOptions& options) {
    ensureOutputDir(scene.outputDir);
    if (const size_t n = removeStaleTemporaries(scene.outputDir))
        logInfo("removed " + std::to_string(n) + " temporary file(s) left by an interrupted run under " + scene.outputDir);
    writeTextFileAtomic((fs::path(scene.outputDir) / "scene.resolved.json").string(), scene.toJson().dump(2) + "\n");
    if (!scene.renderVdb.empty()) return renderExistingVdb(scene, options);
    RunSummary summary;
    const json sceneJson = scene.toJson();

    // 1. Footage: synthetic footage is made on first use (or when its settings changed).
    if (scene.synthetic) {
        const std::string dir = stageDir(scene, "footage");
        const json stamp = {{"stage", "footage"}, {"settings", sceneJson["footage"]["synthetic"]}};
        RunSummary::Stage st{"footage", dir};
        const auto t0 = Clock::now();
        if (!options.force && stampMatches(dir, stamp) && fs::exists(scene.footagePath)) {
            st.skipped = true;
        } else {
            ensureOutputDir(dir);
            clearStamp(dir);
            writeSynthClip(dir, *scene.synthetic);
            writeStamp(dir, stamp);
        }
        st.seconds = since(t0);
        summary.stages.push_back(st);
    }
    summary.footage = scene.footagePath;

    // 2. Segmentation and 3. fit: sequential over frames, so each is one stage.
    Footage footage(scene.footagePath, scene.footage);
    const json clipId = fileIdentity(scene.footagePath);
    const std::string segDir = stageDir(scene, "segment");
    const std::string fitDir = stageDir(scene, "fit");
    const json segStamp = {{"stage", "segment"}, {"clip", clipId}, {"footage", sceneJson["footage"]},
                           {"settings", sceneJson["segment"]}};
    const json fitStamp = {{"stage", "fit"}, {"segment", segStamp}, {"settings", sceneJson["fit"]}};
    summary.silhouettes = segDir;
    summary.fitJson = (fs::path(fitDir) / "fit.json").string();
    summary.overlays = fitDir;

    const bool segDone = !options.force && stampMatches(segDir, segStamp);
    const bool fitDone = segDone && stampMatches(fitDir, fitStamp);
    // Both from one decoding pass of the clip (fitClip): when segmentation is redone, the fit is
    // redone with it, frame by frame; a fit alone reads the silhouettes.
    ClipFitJob fitJob;
    fitJob.footage = &footage;
    fitJob.silhouetteDir = segDir;
    fitJob.segmentOptions = scene.segment;
    fitJob.fitOptions = scene.fit;
    fitJob.fitDir = fitDir;
    fitJob.fps = footage.fps();
    fitJob.sourceClip = scene.footagePath;
    {
        RunSummary::Stage st{"segment", segDir};
        const auto t0 = Clock::now();
        if (segDone) {
            st.skipped = true;
        } else {
            clearStamp(segDir);
            ensureOutputDir(fitDir);
            clearStamp(fitDir);
            logInfo("segment, fit: " + fitClip(fitJob).times.summary());
            writeStamp(segDir, segStamp);
            writeStamp(fitDir, fitStamp);
        }
        st.seconds = since(t0);
        summary.stages.push_back(st);
    }
    {
        RunSummary::Stage st{"fit", fitDir};
        const auto t0 = Clock::now();
        if (fitDone || !segDone) {
            st.skipped = fitDone;  // else made with the segmentation, its time counted there
        } else {
            ensureOutputDir(fitDir);
            clearStamp(fitDir);
            fitJob.segment = false;
            fitJob.frames = footage.frameNumbers();
            logInfo("fit: " + fitClip(fitJob).times.summary());
            writeStamp(fitDir, fitStamp);
        }
        st.seconds = since(t0);
        summary.stages.push_back(st);
    }

    // 4. Extension to any length with video-texture loops (optional).
    std::string motionFit = summary.fitJson;
    json motionStamp = fitStamp;
    if (scene.extendFrames > 0) {
        const std::string dir = stageDir(scene, "extend");
        const json stamp = {{"stage", "extend"}, {"fit", fitStamp}, {"settings", sceneJson["extend"]}};
        RunSummary::Stage st{"extend", dir};
        const auto t0 = Clock::now();
        motionFit = (fs::path(dir) / "long.json").string();
        if (!options.force && stampMatches(dir, stamp) && fs::exists(motionFit)) {
            st.skipped = true;
        } else {
            ensureOutputDir(dir);
            clearStamp(dir);
            const FitSequence fitted = readFitJson(summary.fitJson);
            const ExtendResult ext = extendSequence(fitted, scene.extendFrames, scene.extend);
            writeExtendJson(motionFit, ext, summary.fitJson);
            writeStamp(dir, stamp);
        }
        st.seconds = since(t0);
        summary.stages.push_back(st);
        motionStamp = stamp;
    }
    summary.motionFit = motionFit;

    // 5. VDB cache, frame by frame: an interrupted run resumes at the first missing frame. The
    // motion fit, its output frames and the shape settings are shared by every later stage.
    const bool needCache = options.wants("cache") || options.wants("render");
    if (!(options.wants("preview") || (scene.cacheEnabled && needCache))) return summary;
    const FitSequence seq = readFitJson(motionFit);
    std::vector<int> frames;
    for (const FitFrame& f : seq.frames) frames.push_back(f.frame);
    frames = selectFrames(frames, options.frames, motionFit);
    if (options.prepare) frames.clear();  // stage folders readied, no frame rendered
    // An auto-framed render camera frames the sequence's first frame on disk, whichever frames a
    // process renders: that frame is baked first (by --prepare on a farm), so every chunk and
    // every resumed run frames the same one.
    std::vector<int> cacheFrames = frames;
    const bool autoFramed = scene.renderEnabled && !scene.matchFootageCamera && scene.render.camera.autoFrame;
    if (autoFramed && options.wants("render") && !seq.frames.empty()) {
        const int first = seq.frames.front().frame;
        if (cacheFrames.empty() || cacheFrames.front() != first) cacheFrames.insert(cacheFrames.begin(), first);
    }
    const json shapeStamp = {{"input", motionStamp},
                             {"settings", {{"shape", sceneJson["shape"]}, {"motion", sceneJson["motion"]},
                                           {"density", sceneJson["density"]}, {"wind", sceneJson["wind"]},
                                           {"cache", sceneJson["cache"]}}}};
    if (scene.cacheEnabled && needCache) {
        const std::string dir = stageDir(scene, "cache");
        CacheOptions cache = scene.cache;
        cache.fitPath = motionFit;
        cache.outDir = dir;
        json stamp = shapeStamp;
        stamp["stage"] = "cache";
        RunSummary::Stage st{"cache", dir};
        const auto t0 = Clock::now();
        std::vector<FrameFile> files{{cache.prefix, "vdb"}};
        if (cache.nanovdb) files.push_back({cache.prefix, "nvdb"});
        if (cache.mesh) files.push_back({"funnel", "obj"});
        startFrameStage(dir, stamp, files, options.force);
        cache.frames = missingFrames(cacheFrames, dir, files);
        if (cache.frames.empty() && cache.mesh && !cacheFrames.empty() &&
            !controlPointsList(fs::path(dir) / "control_points.json", cacheFrames))
            cache.frames = std::to_string(cacheFrames.back());  // redoing one frame rebuilds the file
        if (cache.frames.empty()) st.skipped = true;
        else writeCache(cache);
        st.seconds = since(t0);
        summary.stages.push_back(st);
        summary.cacheDir = dir;
        summary.cachePattern = (fs::path(dir) / (cache.prefix + ".####.vdb")).string();
    }
    runViewStages(scene, options, sceneJson, shapeStamp, seq, frames, summary);
    return summary;
}

}  // namespace tornado
