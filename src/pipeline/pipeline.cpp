#include "tornado/pipeline/pipeline.h"

#include <algorithm>
#include <chrono>
#include <iterator>
#include <optional>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <memory>

#include "tornado/core/atomic_file.h"
#include "tornado/core/error.h"
#include "tornado/core/image_io.h"
#include "tornado/core/log.h"
#include "tornado/fit/fit_clip.h"
#include "tornado/core/frame_range.h"
#include "tornado/footage/footage.h"
#include "tornado/look/plate_analysis.h"
#include "tornado/look/plate_colour.h"
#include "tornado/motion/video_texture.h"
#include "tornado/pipeline/run_lock.h"
#include "stage_outputs.h"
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

/// Frame numbers of `all` with any of their files missing or not whole, as a frame spec ("" when
/// none). A file that is there but not whole is named in a warning (its frame is redone).
std::string framesToDo(const std::string& stage, const std::vector<int>& all, const std::string& dir,
                       const std::vector<FrameFile>& files) {
    std::string spec;
    for (int f : all) {
        bool redo = false;
        for (const FrameFile& ff : files) {
            const std::string path = framePath(dir, ff.prefix, f, ff.ext);
            if (!fs::exists(path)) {
                redo = true;
                break;
            }
            if (const std::string why = outputFileProblem(path); !why.empty()) {
                logWarn("stage " + stage + ": " + why + "; frame " + std::to_string(f) + " is redone");
                redo = true;
                break;
            }
        }
        if (redo) spec += (spec.empty() ? "" : ",") + std::to_string(f);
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

using Clock = std::chrono::steady_clock;
double since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

/// A per-frame EXR stage's movie (aovs.movie): <dir>/tornado.mp4 over every frame of the stage.
/// It is drawn from memory with the frames when one process renders them all; a run that
/// rendered only some (a resumed run) or none of them (the farm's last job, a movie turned on
/// after the frames) encodes it from the frames' EXRs. A run over part of the frames (a farm
/// chunk) leaves it to the run that has them all. Frames made from other settings take their
/// movie with them.
struct StageMovie {
    bool wanted = false;  // aovs.movie and this run covers every frame
    std::string path;
    bool fromMemory = false;  // the stage's process writes it with the frames
    bool rendered = false;  // some frame was rendered by this run

    StageMovie(bool movie, const std::string& dir, const std::vector<int>& frames, size_t allFrames, const json& stamp,
               bool force)
        : wanted(movie && !frames.empty() && frames.size() == allFrames),
          path((fs::path(dir) / "tornado.mp4").string()) {
        std::error_code ec;
        if (force || !stampMatches(dir, stamp) || !movie) fs::remove(path, ec);
    }
    /// Before the stage's work on `todo`: whether its process writes the movie (all frames).
    bool inProcess(const std::string& todo, const std::vector<int>& frames) {
        rendered = true;
        std::string all;
        for (int f : frames) all += (all.empty() ? "" : ",") + std::to_string(f);
        fromMemory = wanted && todo == all;
        return fromMemory;
    }
    /// After the stage: the movie from the EXRs, when it is wanted and not written yet.
    void finish(const std::string& exrPattern, const std::vector<int>& frames, double fps, int crf) {
        if (!wanted || fromMemory || (!rendered && fs::exists(path))) return;
        const auto t0 = Clock::now();
        preview::writeExrSequenceMovie(exrPattern, frames, path, fps, crf);
        logInfo("movie " + path + " from " + std::to_string(frames.size()) + " frames on disk in " +
                std::to_string(since(t0)).substr(0, 5) + " s");
    }
};

/// Ascending frames as a frame spec, runs of consecutive frames as ranges: "1-6,9,12-13".
std::string frameListText(const std::vector<int>& frames) {
    std::string text;
    for (size_t i = 0; i < frames.size();) {
        size_t j = i;
        while (j + 1 < frames.size() && frames[j + 1] == frames[j] + 1) ++j;
        text += (text.empty() ? "" : ",") + std::to_string(frames[i]) + (j > i ? "-" + std::to_string(frames[j]) : "");
        i = j + 1;
    }
    return text;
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

/// A stage's stamp: what its outputs were made from. `inputs` are the stamps (or file
/// identities) of what it reads; its settings are the scene sections it depends on
/// (sceneSectionsOf), so no stage can miss a section.
json stageStamp(const json& sceneJson, const std::string& stage, const json& inputs) {
    return {{"stage", stage}, {"inputs", inputs}, {"settings", stageSettings(sceneJson, stage)}};
}

/// Stamp check, work, stamp, timing: the bookkeeping every stage shares. Whole-folder work is
/// done inside the run lock's folder section (one run at a time).
class StageRunner {
public:
    StageRunner(RunSummary& summary, bool force, RunLock* lock) : summary_(summary), force_(force), lock_(lock) {}

    /// A stage that writes its folder as a whole: skipped when its stamp matches and `problem`
    /// (if given: why its outputs are not whole, "" when they are) finds nothing; else, with a
    /// warning naming the problem, the stamp is cleared, `work` runs and the stamp is written
    /// after all its outputs. Returns true when it was skipped.
    bool whole(const std::string& name, const std::string& dir, const json& stamp, const std::function<void()>& work,
               const std::function<std::string()>& problem = {}) {
        RunLock::FolderSection section(lock_);
        const auto t0 = Clock::now();
        RunSummary::Stage st{name, dir};
        bool skip = !force_ && stampMatches(dir, stamp);
        if (skip && problem) {
            if (const std::string why = problem(); !why.empty()) {
                logWarn("stage " + name + " is marked done, but " + why + "; the stage is redone");
                skip = false;
            }
        }
        if (skip) {
            st.skipped = true;
        } else {
            ensureOutputDir(dir);
            clearStamp(dir);
            work();
            writeStamp(dir, stamp);
        }
        st.seconds = since(t0);
        summary_.stages.push_back(st);
        return st.skipped;
    }

    /// A per-frame stage: frames made from other settings are removed (startFrameStage), then
    /// `work` gets the frames of `frames` that lack any of `files` as a frame spec; skipped when
    /// none does.
    void perFrame(const std::string& name, const std::string& dir, const json& stamp, const std::vector<FrameFile>& files,
                  const std::vector<int>& frames, const std::function<void(const std::string&)>& work,
                  const std::function<std::string(std::string)>& adjust = {}) {
        const auto t0 = Clock::now();
        RunSummary::Stage st{name, dir};
        {
            RunLock::FolderSection section(lock_);  // a reset removes every run's frames
            startFrameStage(dir, stamp, files, force_);
        }
        std::string todo = framesToDo(name, frames, dir, files);
        if (adjust) todo = adjust(todo);
        if (frames.empty()) st.noFrames = true;
        else if (todo.empty()) st.skipped = true;
        else work(todo);
        st.seconds = since(t0);
        summary_.stages.push_back(st);
    }

    /// A stage whose outputs an earlier stage's work made (its time counted there): recorded as
    /// run, in no time.
    void madeBy(const std::string& name, const std::string& dir) { summary_.stages.push_back({name, dir}); }

private:
    RunSummary& summary_;
    bool force_;
    RunLock* lock_;
};

}  // namespace

namespace {

/// The footage's view (camera.match_footage): the perspective camera that sees the first fitted
/// frame's foot and top on their rows (render::matchedCamera), the horizon the segmentation found
/// (the median ground row of its report) as its starting pitch.
render::MatchedCamera matchFootageView(const Scene& scene, const FitSequence& seq, const std::string& silhouettes) {
    TORNADO_CHECK(!seq.frames.empty());
    const FunnelParams& p = seq.frames.front().params;
    render::FootageView v;
    v.imageWidth = seq.imageWidth;
    v.imageHeight = seq.imageHeight;
    v.baseRow = p.y;
    v.topRow = p.y - p.height;
    v.baseColumn = p.x;
    v.metersPerPixel = metersPerPixelFor(seq, scene.cache.shape);
    const fs::path report = fs::path(silhouettes) / "segment_report.json";
    std::error_code ec;
    if (!silhouettes.empty() && fs::exists(report, ec)) {
        try {
            std::vector<double> rows;
            const json doc = json::parse(readTextFile(report.string()));
            for (const json& f : doc.at("frames"))
                if (f.value("ground_row", -1.0) >= 0) rows.push_back(f.value("ground_row", -1.0));
            if (!rows.empty()) {
                std::nth_element(rows.begin(), rows.begin() + rows.size() / 2, rows.end());
                v.horizonRow = rows[rows.size() / 2];
            }
        } catch (const json::exception&) {
            // A report we cannot read leaves the pitch to the funnel's foot and top.
        }
    }
    const render::MatchedCamera m = render::matchedCamera(v, scene.match);
    logInfo("matched camera: " + std::to_string(int(std::lround(scene.match.fovDegrees))) + " deg fov, " +
            std::to_string(int(std::lround(m.distanceMeters))) + " m from the funnel, pitch " +
            std::to_string(m.pitchDegrees).substr(0, 5) + " deg, horizon at row " +
            std::to_string(int(std::lround(m.horizonRow))) +
            (v.horizonRow >= 0 ? " (the footage's: " + std::to_string(int(std::lround(v.horizonRow))) + ")" : ""));
    return m;
}

std::string segmentReportPath(const std::string& segDir) { return (fs::path(segDir) / "segment_report.json").string(); }

/// The clip's look (segment/look.json), or the defaults when the segmentation wrote none.
PlateLook clipLook(const std::string& segDir) {
    const fs::path lookPath = fs::path(segDir) / "look.json";
    return fs::exists(lookPath) ? plateLookFromJson(json::parse(readTextFile(lookPath.string())), lookPath.string())
                                : defaultPlateLook();
}

/// The footage's cameras as the matched view follows them: for every output frame the clip
/// frame its plate is (an extended sequence's frames[].extend.source_frame; else the frame
/// itself) and, per clip frame of the shot, the image motion from the reference frame's view to
/// that frame's (the inverse of its to_reference; listed when it moves). The view follows the
/// motion of the frame itself; an extended frame has no camera of its own, so its view is the
/// reference's (a steady camera) while its plate is still read through the camera that filmed
/// its source frame.
struct FootageCameras {
    std::map<int, int> plateFrames;   ///< output frame -> clip frame (extended sequences)
    std::map<int, Affine2> motion;    ///< clip frame -> reference view -> its view
    bool extended = false;
};

FootageCameras footageCameras(const FitSequence& shot, const std::string& motionFit, bool extended) {
    FootageCameras c;
    c.extended = extended;
    for (const FitFrame& f : shot.frames)
        if (!f.viewToReference.isIdentity()) c.motion[f.frame] = f.viewToReference.inverse();
    if (extended) {
        try {
            const json fit = json::parse(readTextFile(motionFit));
            for (const json& f : fit.at("frames"))
                if (f.contains("extend"))
                    c.plateFrames[f.at("frame").get<int>()] = f["extend"].at("source_frame").get<int>();
        } catch (const json::exception& e) {
            throw InputError(motionFit + ": cannot read the extension's source frames: " + e.what());
        }
    }
    return c;
}

/// The shot the 3D stages use: the scene's (shape.shot), or the extension's one shot.
std::string shotChoice(const Scene& scene) { return scene.extendFrames > 0 ? std::string("longest") : scene.cache.shape.shot; }

/// The shot that filmed `seq` (the motion fit's shot), whose cameras the matched view follows:
/// `seq` itself, or for an extension the fit's shot it plays frames of.
FitSequence filmedShot(const Scene& scene, const std::string& fitJson, const FitSequence& seq) {
    return scene.extendFrames > 0 ? readFitShot(fitJson, scene.cache.shape.shot) : seq;
}

/// The cache's and the preview's inCloudFraction: per output frame, the top part of its funnel the
/// segmentation followed up into the cloud band (segment_report.json's in_cloud_rows of the clip
/// frame it shows, over the fit's height there; an extended frame's is its source frame's).
InCloudFractions inCloudFractions(const std::string& segDir, const FitSequence& shot, const FootageCameras& cameras) {
    std::map<int, double> rows, out;
    const fs::path reportPath = segmentReportPath(segDir);
    std::error_code ec;
    if (!fs::exists(reportPath, ec)) return out;
    try {
        const json report = json::parse(readTextFile(reportPath.string()));
        for (const json& f : report.at("frames"))
            if (f.value("in_cloud_rows", 0) > 0) rows[f.at("frame").get<int>()] = f.value("in_cloud_rows", 0);
    } catch (const json::exception& e) {
        throw InputError(reportPath.string() + ": cannot read the frames' in_cloud_rows: " + e.what());
    }
    std::map<int, double> fraction;  // clip frame -> fraction
    for (const FitFrame& f : shot.frames)
        if (const auto it = rows.find(f.frame); it != rows.end() && f.params.height > 0)
            // The rows are the frame's own pixels, the (stabilised) height the reference's.
            fraction[f.frame] = std::min(1.0, it->second * f.viewToReference.scale() / f.params.height);
    if (!cameras.extended) return fraction;
    for (const auto& [frame, source] : cameras.plateFrames)
        if (const auto it = fraction.find(source); it != fraction.end()) out[frame] = it->second;
    return out;
}

/// Cd from the plate (cache.plate_colour with the matched view): output frame f's colour field
/// projects through the matched camera onto its source frame of the clip (for an extended
/// sequence the frame the extension played, frames[].extend.source_frame), moved by that
/// frame's camera motion (a handheld clip: the reference's pixels to the frame's), with that
/// frame's silhouette, cloud-base and ground rows and the clip's look (segment/look.json).
/// Frames are read as they are baked (the cache bakes one frame after another).
std::function<std::unique_ptr<ColourField>(const FrameContext&, const std::string&)> plateColourOf(
    Footage& footage, const std::string& segDir, const FootageCameras& cameras, const FootageProjection& projection) {
    auto rows = std::make_shared<std::map<int, PlateRows>>(readPlateRows(segmentReportPath(segDir)));
    const PlateLook look = clipLook(segDir);
    // The frame last read (the funnel's and the deck's Cd of a frame share it).
    struct Plate {
        int frame = -1;
        ImageF image;
        Mask silhouette;
    };
    auto last = std::make_shared<Plate>();
    return [&footage, segDir, cameras, projection, look, rows, last](
               const FrameContext& ctx, const std::string& volume) -> std::unique_ptr<ColourField> {
        if (ctx.empty) return nullptr;
        if (footage.frameNumbers().empty()) return nullptr;
        // An extended frame's source frame; the clip's nearest (a held frame past its ends).
        const int f = clipFrameFor(ctx.frame, footage.frameNumbers(), cameras.plateFrames);
        const std::string sil = framePath(segDir, "silhouette", f, "png");
        if (!fs::exists(sil)) return nullptr;
        if (last->frame != f) {
            last->image = decodeSrgbImage(footage.read(f));
            last->silhouette = readMask(sil);
            last->frame = f;
        }
        const PlateRows r = rows->count(f) ? rows->at(f) : PlateRows{};
        PlateColourOptions po;
        po.funnel = volume == "tornado";
        if (const auto it = cameras.motion.find(f); it != cameras.motion.end()) po.toFrame = it->second;
        return std::make_unique<PlateColour>(last->image, last->silhouette, projection, look, r.cloudBase, r.ground, f,
                                             po);
    };
}

json matchedStamp(const render::MatchedCamera& m) {
    const render::CameraOptions& c = m.camera;
    return json{{"position", {c.position.x, c.position.y, c.position.z}},
                {"look_at", {c.lookAt.x, c.lookAt.y, c.lookAt.z}},
                {"fov", c.fovDegrees}};
}

/// The sky and the sun from the clip's look (segment/look.json, with the matched view and
/// render.sky/sun.from_plate), for both renderers.
void applyPlateLook(const Scene& scene, bool matched, const std::string& silhouettes, render::RenderOptions& renderOptions,
                    preview::PreviewOptions& previewOptions) {
    // The clip's look (segment/look.json), read once for the sky and the sun of both renderers.
    const fs::path lookPath = fs::path(silhouettes) / "look.json";
    const bool fromPlate = matched && (scene.render.sky.fromPlate || scene.render.sun.fromPlate) && fs::exists(lookPath);
    const PlateLook look = fromPlate ? plateLookFromJson(json::parse(readTextFile(lookPath.string())), lookPath.string())
                                     : PlateLook{};
    if (fromPlate && scene.render.sky.fromPlate) {
        // The clip's sky (linear, as the plate shows it).
        const auto toF = [](const Vec3& v) { return render::Vec3f{float(v.x), float(v.y), float(v.z)}; };
        const auto text = [](const Vec3& v) {
            char b[64];
            std::snprintf(b, sizeof b, "(%.3f, %.3f, %.3f)", v.x, v.y, v.z);
            return std::string(b);
        };
        if (look.skyHorizon.estimated) renderOptions.sky.horizon = previewOptions.sky.horizon = toF(look.skyHorizon.linear);
        if (look.skyZenith.estimated) renderOptions.sky.zenith = previewOptions.sky.zenith = toF(look.skyZenith.linear);
        logInfo("sky from the plate (linear): horizon " + text(look.skyHorizon.linear) + ", zenith " +
                text(look.skyZenith.linear));
    }
    if (fromPlate && scene.render.sun.fromPlate) {
        if (const auto dir = sunFromPlate(look, scene.render.sun.direction, scene.render.sun.plateElevationDegrees)) {
            renderOptions.sun.direction = previewOptions.sun.direction = *dir;
            char b[160];
            std::snprintf(b, sizeof b, "sun from the plate: lit on the %s, %s, %.0f deg up: direction (%.3f, %.3f, %.3f)",
                          sunSideName(look.sunSide), sunFacingName(look.sunFacing),
                          scene.render.sun.plateElevationDegrees, dir->x, dir->y, dir->z);
            logInfo(b);
        }
    }
}

/// The render stage's job for the cache's frames: the footage's camera motion followed by the
/// matched view (an extended frame's is the reference's) and its plate, seen through the camera
/// that filmed it. `renderOptions` already holds the matched camera and size.
render::RenderJob renderStageJob(const Scene& scene, const FitSequence& seq, const RunSummary& summary,
                                 const std::optional<render::MatchedCamera>& matched, const FootageCameras& cameras,
                                 const render::RenderOptions& renderOptions) {
    render::RenderJob job;
    job.vdb = summary.cachePattern;
    if (!summary.deckPattern.empty()) job.volumes.push_back(summary.deckPattern);
    if (matched) {  // the ground seen in the footage, projected through its camera
        job.plate = scene.footagePath;
        job.plateWidth = seq.imageWidth;
        job.plateCamera = matched->camera;
        if (!cameras.extended) job.viewMotion = cameras.motion;
        job.plateFrames = cameras.plateFrames;
        job.plateMotion = cameras.motion;
        job.motionWidth = seq.imageWidth;
    }
    job.out = (fs::path(stageDir(scene, "render")) / "tornado.####.exr").string();
    job.options = renderOptions;
    job.movieFps = seq.fps > 0 ? seq.fps : 24;
    return job;
}

/// The matched view's options for both renderers: the footage's own view, at the fit's image size.
void applyMatchedView(const render::MatchedCamera& matched, const FitSequence& seq, render::RenderOptions& renderOptions,
                      preview::PreviewOptions& previewOptions) {
    renderOptions.camera = previewOptions.camera = matched.camera;
    renderOptions.width = previewOptions.width = seq.imageWidth;
    renderOptions.height = previewOptions.height = seq.imageHeight;
}

/// Render, preview and compare: per-frame EXR stages over the cache's frames, then the report.
/// `inCloud`: the cache's inCloudFraction, for the preview's deck.
void runViewStages(const Scene& scene, const RunOptions& options, const json& sceneJson, const json& cacheStamp,
                   const json& motionStamp, const FitSequence& seq, const std::vector<int>& frames,
                   StageRunner& stages, RunSummary& summary, const std::optional<render::MatchedCamera>& matched,
                   const FootageCameras& cameras, const InCloudFractions& inCloud) {
    const bool extended = scene.extendFrames > 0;
    json renderStamp, previewStamp;
    render::RenderOptions renderOptions = scene.render;
    preview::PreviewOptions previewOptions = scene.preview;
    applyPlateLook(scene, matched.has_value(), summary.silhouettes, renderOptions, previewOptions);
    if (matched) {
        // The footage's own view, at the fit's image size; the preview's funnel through its pinhole.
        applyMatchedView(*matched, seq, renderOptions, previewOptions);
        previewOptions.shape.projection = matched->projection;
        // The plate as the render has it: its ground projected from the footage, its deck
        // coloured by the cache's rule for the deck's Cd (with the segmentation's rows).
        previewOptions.plate.footagePath = scene.footagePath;
        previewOptions.plate.workingWidth = seq.imageWidth;
        previewOptions.plate.camera = matched->camera;
        if (scene.previewEnabled) {
            previewOptions.plate.look = clipLook(summary.silhouettes);
            if (fs::exists(segmentReportPath(summary.silhouettes)))
                previewOptions.plate.rows = readPlateRows(segmentReportPath(summary.silhouettes));
        }
    }
    if (scene.renderEnabled && options.wants("render") && !summary.cachePattern.empty()) {
        const std::string dir = stageDir(scene, "render");
        renderStamp = stageStamp(sceneJson, "render", {{"cache", cacheStamp}, {"matched", matched ? matchedStamp(*matched) : json()}});
        render::RenderJob job = renderStageJob(scene, seq, summary, matched, cameras, renderOptions);
        StageMovie movie(renderOptions.aovs.movie, dir, frames, seq.frames.size(), renderStamp, options.force);
        stages.perFrame("render", dir, renderStamp, exrFiles(renderOptions.aovs), frames, [&](const std::string& todo) {
            job.frames = todo;
            job.options.aovs.movie = movie.inProcess(todo, frames);
            render::renderSequence(job);
        });
        movie.finish(job.out, frames, job.movieFps, renderOptions.aovs.movieCrf);
        summary.renderPattern = job.out;
        if (movie.wanted) summary.renderMovie = movie.path;
    }
    if (scene.previewEnabled && options.wants("preview")) {
        const std::string dir = stageDir(scene, "preview");
        previewStamp = stageStamp(sceneJson, "preview",
                                  {{"motion", motionStamp}, {"matched", matched ? matchedStamp(*matched) : json()}});
        preview::PreviewOptions p = previewOptions;
        p.fitPath = summary.motionFit;
        if (scene.extendFrames > 0) p.shape.shot = "longest";  // the extension is one shot
        p.out = (fs::path(dir) / "tornado.####.exr").string();
        // Footage colours, an extended frame's read from its source frame (as the cache's Cd).
        if (scene.previewColourFromFootage) p.colour.footagePath = scene.footagePath;
        p.footageFrames = cameras.plateFrames;
        p.footageMotion = cameras.motion;
        p.followFootageCamera = matched && !extended;
        // The cache's fractions: the preview's wall cloud leaves the same top of the funnel uncovered.
        p.inCloudFraction = inCloud;
        StageMovie movie(p.aovs.movie, dir, frames, seq.frames.size(), previewStamp, options.force);
        stages.perFrame("preview", dir, previewStamp, exrFiles(p.aovs), frames, [&](const std::string& todo) {
            p.frames = todo;
            preview::PreviewOptions run = p;
            run.aovs.movie = movie.inProcess(todo, frames);
            preview::runPreview(run);
        });
        movie.finish(p.out, frames, seq.fps > 0 ? seq.fps : 24, p.aovs.movieCrf);
        summary.previewPattern = p.out;
        if (movie.wanted) summary.previewMovie = movie.path;
    }
    if (scene.compareEnabled && scene.renderEnabled && scene.previewEnabled && !frames.empty() &&
        options.wants("compare") && !summary.renderPattern.empty() && !summary.previewPattern.empty()) {
        const std::string dir = stageDir(scene, "compare");
        std::vector<int> firstMiddleLast{frames.front(), frames[frames.size() / 2], frames.back()};
        firstMiddleLast.erase(std::unique(firstMiddleLast.begin(), firstMiddleLast.end()), firstMiddleLast.end());
        std::string chosen = scene.compareFrames;
        if (chosen.empty()) {
            chosen = frameListText(firstMiddleLast);
        } else {
            // A run over part of the frames (--frames, a farm chunk) compares the chosen frames it
            // rendered, or, with none of them, its own first, middle and last.
            const std::vector<int> configured = parseFrameSpec(chosen, 1 << 30, "compare.frames");
            std::vector<int> kept;
            for (int f : configured)
                if (std::binary_search(frames.begin(), frames.end(), f)) kept.push_back(f);
            const std::string range = "this run's frames " + frameListText(frames);
            if (kept.empty()) {
                logInfo("compare: none of compare.frames " + chosen + " is in " + range + "; comparing its first, middle "
                        "and last frames instead: " + frameListText(firstMiddleLast));
                chosen = frameListText(firstMiddleLast);
            } else if (kept.size() != configured.size()) {
                logInfo("compare: frames " + frameListText(kept) + " of compare.frames " + chosen +
                        " (the others are not in " + range + ")");
                chosen = frameListText(kept);
            }
        }
        const json stamp =
            stageStamp(sceneJson, "compare", {{"render", renderStamp}, {"preview", previewStamp}, {"frames", chosen}});
        stages.whole("compare", dir, stamp, [&] {
            preview::CompareJob job;
            job.preview = summary.previewPattern;
            job.render = summary.renderPattern;
            job.frames = chosen;
            job.out = dir;
            job.fit = summary.motionFit;
            job.movie = scene.compareMovie;
            std::error_code ec;  // an earlier run's movies go (they are written again when wanted)
            for (const char* m : {"preview_vs_render.mp4", "input_vs_render.mp4"}) fs::remove(fs::path(dir) / m, ec);
            if (!extended) {
                job.footage = scene.footagePath;
                job.silhouettes = summary.silhouettes;
            }
            preview::runCompare(job);
        });
        if (scene.compareMovie)
            for (const char* m : {"preview_vs_render.mp4", "input_vs_render.mp4"})
                if (fs::exists(fs::path(dir) / m)) summary.compareMovies.push_back((fs::path(dir) / m).string());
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

namespace {

/// FNV-1a, 64 bits, as hex: the same text gives the same key on every machine of a farm.
std::string textKey(const std::string& text) {
    uint64_t h = 14695981039346656037ull;
    for (const char c : text) h = (h ^ uint64_t(static_cast<unsigned char>(c))) * 1099511628211ull;
    char buf[17];
    std::snprintf(buf, sizeof buf, "%016llx", static_cast<unsigned long long>(h));
    return buf;
}

/// What this run writes in its output folder (RunLock): a run over some frames (--frames, a
/// farm chunk) claims those frames of these settings; any other run the whole folder. (A chunk
/// may also bake the sequence's first frame, the auto-framing anchor, if it is missing: every
/// chunk bakes it alike, written under a temporary name and renamed, so two chunks can.)
RunClaim runClaim(const Scene& scene, const RunOptions& options, const json& sceneJson) {
    RunClaim claim;
    claim.sceneKey = textKey(sceneJson.dump());
    claim.allFrames = options.frames.empty() || options.force || options.prepare;
    if (!claim.allFrames) {
        claim.frames = plannedFrames(scene, options);
        claim.frameSpec = options.frames;
    }
    return claim;
}

}  // namespace

RunSummary runScene(const Scene& scene, const RunOptions& options) {
    ensureOutputDir(scene.outputDir);
    const json sceneJson = scene.toJson();
    RunLock lock(scene.outputDir, runClaim(scene, options, sceneJson), options.wait);
    // The analysis stages and this folder's own files, one run at a time.
    std::optional<RunLock::FolderSection> analysis;
    analysis.emplace(&lock);
    if (const size_t n = removeStaleTemporaries(scene.outputDir))
        logInfo("removed " + std::to_string(n) + " temporary file(s) left by an interrupted run under " + scene.outputDir);
    writeTextFileAtomic((fs::path(scene.outputDir) / "scene.resolved.json").string(), sceneJson.dump(2) + "\n");
    if (!scene.renderVdb.empty()) {
        analysis.reset();
        return renderExistingVdb(scene, options);
    }
    RunSummary summary;
    StageRunner stages(summary, options.force, &lock);

    // 1. Footage: synthetic footage is made on first use (or when its settings changed).
    if (scene.synthetic) {
        const std::string dir = stageDir(scene, "footage");
        stages.whole("footage", dir, stageStamp(sceneJson, "footage", json::object()),
                     [&] { writeSynthClip(dir, *scene.synthetic); }, [&] { return footageProblem(scene); });
    }
    summary.footage = scene.footagePath;

    // 2. Segmentation and 3. fit: sequential over frames, so each is one stage.
    Footage footage(scene.footagePath, scene.footage);
    const std::string segDir = stageDir(scene, "segment");
    const std::string fitDir = stageDir(scene, "fit");
    const json segStamp = stageStamp(sceneJson, "segment", {{"clip", fileIdentity(scene.footagePath)}});
    const json fitStamp = stageStamp(sceneJson, "fit", {{"segment", segStamp}});
    summary.silhouettes = segDir;
    summary.fitJson = (fs::path(fitDir) / "fit.json").string();
    summary.overlays = fitDir;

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
    const bool segSkipped = stages.whole(
        "segment", segDir, segStamp,
        [&] {
        ensureOutputDir(fitDir);
        clearStamp(fitDir);
        // With the clip's look (segment/look.json: sky, ground, deck and funnel colours, the lit
        // side), measured on frames of the same pass: the matched view's sky, and what compare
        // measures against.
        fitJob.plateLook = true;
        logInfo("segment, fit: " + fitClip(fitJob).times.summary());
        fitJob.plateLook = false;
        writeStamp(fitDir, fitStamp);
        },
        [&] { return segmentProblem(segDir, footage.frameNumbers()); });
    if (!segSkipped) {
        stages.madeBy("fit", fitDir);  // with the segmentation, its time counted there
    } else {
        stages.whole(
            "fit", fitDir, fitStamp,
            [&] {
                fitJob.segment = false;
                fitJob.frames = footage.frameNumbers();
                logInfo("fit: " + fitClip(fitJob).times.summary());
            },
            [&] { return fitProblem(summary.fitJson, footage.frameNumbers()); });
    }

    // 4. Extension to any length with video-texture loops (optional).
    std::string motionFit = summary.fitJson;
    json motionStamp = fitStamp;
    if (scene.extendFrames > 0) {
        const std::string dir = stageDir(scene, "extend");
        const json stamp = stageStamp(sceneJson, "extend", {{"fit", fitStamp}});
        motionFit = (fs::path(dir) / "long.json").string();
        stages.whole("extend", dir, stamp, [&] {
            const FitSequence fitted = readFitShot(summary.fitJson, scene.cache.shape.shot);
            const ExtendResult ext = extendSequence(fitted, scene.extendFrames, scene.extend);
            writeExtendJson(motionFit, ext, summary.fitJson);
        }, [&] { return wholeFileProblem(motionFit); });
        motionStamp = stamp;
    }
    summary.motionFit = motionFit;
    analysis.reset();  // the per-frame stages take the folder section only to reset a stage

    // 5. VDB cache, frame by frame: an interrupted run resumes at the first missing frame. The
    // motion fit, its output frames and the shape settings are shared by every later stage.
    const bool needCache = options.wants("cache") || options.wants("render");
    if (!(options.wants("preview") || (scene.cacheEnabled && needCache))) return summary;
    // The shot the 3D stages use, stabilised.
    const std::string shot = shotChoice(scene);
    const FitSequence seq = readFitShot(motionFit, shot);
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
    // The footage's view: the cache's funnel is built through its pinhole, so it is an input.
    std::optional<render::MatchedCamera> matched;
    if (scene.matchFootageCamera && !seq.frames.empty()) matched = matchFootageView(scene, seq, summary.silhouettes);
    // The cameras that filmed the shot, which the matched view follows (an extension plays
    // frames of the shot the fit chose).
    FootageCameras cameras;
    const FitSequence shotSeq = filmedShot(scene, summary.fitJson, seq);
    cameras = footageCameras(shotSeq, motionFit, scene.extendFrames > 0);
    const json cacheStamp =
        stageStamp(sceneJson, "cache", {{"motion", motionStamp}, {"matched", matched ? matchedStamp(*matched) : json()}});
    // The funnel the silhouettes followed up into the cloud band stays uncovered by the deck:
    // one set of fractions for the cache's deck and the preview's.
    const bool cacheDeck = scene.cacheEnabled && needCache && scene.cache.deck.enabled;
    const bool previewDeck = scene.previewEnabled && options.wants("preview") && scene.preview.deck.enabled;
    InCloudFractions inCloud;
    if (cacheDeck || previewDeck)
        inCloud = inCloudFractions(segDir, shotSeq, cameras);
    if (scene.cacheEnabled && needCache) {
        const std::string dir = stageDir(scene, "cache");
        CacheOptions cache = scene.cache;
        cache.fitPath = motionFit;
        cache.shape.shot = shot;
        cache.outDir = dir;
        if (matched) cache.shape.projection = matched->projection;
        if (matched && cache.plateColour) cache.colourOf = plateColourOf(footage, segDir, cameras, matched->projection);
        if (cache.deck.enabled) cache.inCloudFraction = inCloud;
        std::vector<FrameFile> files{{cache.prefix, "vdb"}};
        if (cache.nanovdb) files.push_back({cache.prefix, "nvdb"});
        if (cache.deck.enabled) files.push_back({"deck", "vdb"});
        if (cache.deck.enabled && cache.nanovdb) files.push_back({"deck", "nvdb"});
        if (cache.mesh) files.push_back({"funnel", "obj"});
        stages.perFrame(
            "cache", dir, cacheStamp, files, cacheFrames,
            [&](const std::string& todo) {
                cache.frames = todo;
                writeCache(cache);
            },
            [&](std::string todo) {
                if (todo.empty() && cache.mesh && !cacheFrames.empty() &&
                    !controlPointsList(fs::path(dir) / "control_points.json", cacheFrames))
                    todo = std::to_string(cacheFrames.back());  // redoing one frame rebuilds the file
                return todo;
            });
        summary.cacheDir = dir;
        summary.cachePattern = (fs::path(dir) / (cache.prefix + ".####.vdb")).string();
        if (cache.deck.enabled) summary.deckPattern = (fs::path(dir) / "deck.####.vdb").string();
    }
    runViewStages(scene, options, sceneJson, cacheStamp, motionStamp, seq, frames, stages, summary, matched, cameras,
                  inCloud);
    return summary;
}

SceneView sceneView(const Scene& scene) {
    if (!scene.renderVdb.empty())
        throw InputError(scene.file + ": render.vdb scenes render someone else's VDB; there is no shot of ours to "
                         "export (its camera is render.camera)");
    SceneView v;
    RunSummary summary;
    summary.silhouettes = stageDir(scene, "segment");
    summary.fitJson = (fs::path(stageDir(scene, "fit")) / "fit.json").string();
    summary.motionFit = scene.extendFrames > 0 ? (fs::path(stageDir(scene, "extend")) / "long.json").string()
                                               : summary.fitJson;
    for (const std::string& f : {summary.fitJson, summary.motionFit})
        if (!fs::exists(f))
            throw InputError(f + " does not exist: the scene's analysis stages have not run (tornadovdb run " +
                             scene.file + " makes them, with the cache)");
    v.seq = readFitShot(summary.motionFit, shotChoice(scene));
    if (v.seq.frames.empty()) throw InputError(summary.motionFit + ": the shot has no frames");
    for (const FitFrame& f : v.seq.frames) v.frames.push_back(f.frame);
    std::optional<render::MatchedCamera> matched;
    if (scene.matchFootageCamera) matched = matchFootageView(scene, v.seq, summary.silhouettes);
    FootageCameras cameras;
    if (matched) cameras = footageCameras(filmedShot(scene, summary.fitJson, v.seq), summary.motionFit, scene.extendFrames > 0);
    render::RenderOptions renderOptions = scene.render;
    preview::PreviewOptions previewOptions = scene.preview;
    applyPlateLook(scene, matched.has_value(), summary.silhouettes, renderOptions, previewOptions);
    if (matched) applyMatchedView(*matched, v.seq, renderOptions, previewOptions);
    const std::string cacheDir = stageDir(scene, "cache");
    summary.cachePattern = (fs::path(cacheDir) / (scene.cache.prefix + ".####.vdb")).string();
    if (scene.cache.deck.enabled) summary.deckPattern = (fs::path(cacheDir) / "deck.####.vdb").string();
    v.job = renderStageJob(scene, v.seq, summary, matched, cameras, renderOptions);
    v.matched = matched.has_value();
    v.handheld = matched && !cameras.extended && !cameras.motion.empty();
    v.fps = v.seq.fps > 0 ? v.seq.fps : 24;
    v.deckPattern = summary.deckPattern;
    v.fitJson = summary.motionFit;
    return v;
}

}  // namespace tornado
