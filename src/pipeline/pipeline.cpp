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
#include <mutex>

#include <tbb/parallel_for.h>

#include "tornado/core/atomic_file.h"
#include "tornado/core/error.h"
#include "tornado/core/image_io.h"
#include "tornado/core/interrupt.h"
#include "tornado/core/log.h"
#include "tornado/fit/fit_clip.h"
#include "tornado/core/frame_range.h"
#include "tornado/fields/cloud_deck.h"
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
#include "tornado/render/exr_output.h"
#include "tornado/shape/shape_export.h"
#include "tornado/segment/overlay.h"
#include "tornado/track/clean_plate.h"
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

/// Per-frame stages: a stamp that does not match (or `reset`: a --force of the whole run) means
/// the frames on disk are not to be kept, so they are removed before any new frame is written.
/// Frames are written atomically, so every frame file present afterwards is complete and current.
void startFrameStage(const std::string& dir, const json& stamp, const std::vector<FrameFile>& files, bool reset) {
    ensureOutputDir(dir);
    if (!reset && stampMatches(dir, stamp)) return;
    std::error_code ec;
    for (const auto& e : fs::directory_iterator(dir, ec)) {
        const std::string name = e.path().filename().string();
        for (const FrameFile& f : files)
            if (name.rfind(f.prefix + ".", 0) == 0 && e.path().extension() == "." + f.ext) fs::remove(e.path(), ec);
    }
    writeStamp(dir, stamp);
}

/// Ascending frames as a frame spec, runs of consecutive frames as ranges: "1-6,9,12-13".
std::string frameListText(const std::vector<int>& frames) { return frameRangesText(frames, ","); }

/// Frame numbers of `all` with any of their files missing or not whole, as a frame spec ("" when
/// none). A file that is there but not whole is named in a warning (its frame is redone).
std::string framesToDo(const std::string& stage, const std::vector<int>& all, const std::string& dir,
                       const std::vector<FrameFile>& files) {
    std::vector<int> todo;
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
        if (redo) todo.push_back(f);
    }
    return frameListText(todo);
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
/// chunk) leaves it to the run that has them all, unless it forced frames it already held: then
/// the movie is encoded again from the frames on disk when all of them are there. Frames made
/// from other settings take their movie with them.
struct StageMovie {
    bool wanted = false;  // aovs.movie and this run covers every frame
    std::string path;
    bool fromMemory = false;  // the stage's process writes it with the frames
    bool rendered = false;  // some frame was rendered by this run
    bool made = false;  // the movie is on disk, over every frame, after finish
    bool movie, forced;
    std::vector<int> all;  // every frame of the stage

    StageMovie(bool movie, const std::string& dir, const std::vector<int>& frames, const std::vector<int>& all,
               const json& stamp, bool forced)
        : wanted(movie && !frames.empty() && frames.size() == all.size()),
          path((fs::path(dir) / "tornado.mp4").string()), movie(movie), forced(forced && !frames.empty()), all(all) {
        std::error_code ec;
        if (this->forced || !stampMatches(dir, stamp) || !movie) fs::remove(path, ec);
    }
    /// Before the stage's work on `todo`: whether its process writes the movie (all frames).
    bool inProcess(const std::string& todo, const std::vector<int>& frames) {
        rendered = true;
        fromMemory = wanted && todo == frameListText(frames);
        return fromMemory;
    }
    /// After the stage: the movie from the EXRs, when it is wanted and not written yet.
    void finish(const std::string& exrPattern, const std::vector<int>& frames, double fps, int crf) {
        made = wanted;
        if (!wanted && movie && forced) {
            const fs::path dir = fs::path(exrPattern).parent_path();
            const std::string stem = fs::path(exrPattern).stem().stem().string();
            made = std::all_of(all.begin(), all.end(),
                               [&](int f) { return fs::exists(framePath(dir.string(), stem, f, "exr")); });
            if (!made) {
                logInfo("movie " + path +
                        " removed with the frames it showed; the run over every frame makes it again");
                return;
            }
        }
        if (!made || fromMemory || (!rendered && fs::exists(path))) return;
        const auto t0 = Clock::now();
        const std::vector<int>& over = wanted ? frames : all;
        preview::writeExrSequenceMovie(exrPattern, over, path, fps, crf);
        logInfo("movie " + path + " from " + std::to_string(over.size()) + " frames on disk in " +
                std::to_string(since(t0)).substr(0, 5) + " s");
    }
};

/// The frames of `all` (ascending) that `spec` selects ("" = all of them): a farm chunk or a
/// --frames range, checked against the sequence's first and last frame.
std::vector<int> selectFrames(const std::vector<int>& all, const std::string& spec, const std::string& what) {
    if (spec.empty() || all.empty()) return all;
    const std::vector<int> wanted = parseFrameSpec(spec, all.back(), what, all.front());
    std::vector<int> out;
    std::set_intersection(all.begin(), all.end(), wanted.begin(), wanted.end(), std::back_inserter(out));
    return out;
}

/// The frames of `all` (the shot the 3D stages use, ascending) that `spec` selects ("" = all of
/// them). A frame of the clip outside the shot is refused naming the shot, its frames, the shot
/// the frame is in and how to choose that one (--shot N): the 3D stages make one shot's frames.
std::vector<int> selectShotFrames(const std::vector<int>& all, const std::string& spec, const std::string& fitJson,
                                  const std::string& choice) {
    if (spec.empty() || spec == "all" || all.empty()) return all;
    const FitSequence fit = readFitJson(fitJson);
    const std::vector<Shot> shots = shotsOf(fit);
    if (shots.size() < 2 || fit.frames.empty()) return selectFrames(all, spec, fitJson);
    const size_t k = chooseShot(shots, choice, fitJson);
    // Against the clip's frames, an open range ("31-") ending at the shot's last.
    std::string bounded;
    for (size_t at = 0; at <= spec.size();) {
        const size_t comma = std::min(spec.find(',', at), spec.size());
        std::string item = spec.substr(at, comma - at);
        const size_t x = item.find('x'), dash = item.find('-');
        const std::string range = item.substr(0, x);
        if (dash != std::string::npos && range.find_last_not_of(' ') == dash)
            item = range.substr(0, dash + 1) + std::to_string(shots[k].last) +
                   (x == std::string::npos ? "" : item.substr(x));
        bounded += (bounded.empty() ? "" : ",") + item;
        at = comma + 1;
    }
    const std::vector<int> wanted = parseFrameSpec(bounded, fit.frames.back().frame, fitJson, fit.frames.front().frame);
    std::vector<int> outside;
    for (int f : wanted)
        if (f < shots[k].first || f > shots[k].last) outside.push_back(f);
    if (outside.empty()) return selectFrames(all, bounded, fitJson);
    size_t other = k;
    for (size_t i = 0; i < shots.size(); ++i)
        if (outside.front() >= shots[i].first && outside.front() <= shots[i].last) other = i;
    const std::string range = std::to_string(shots[k].first) + "-" + std::to_string(shots[k].last);
    throw InputError("--frames " + spec + ": frame" + (outside.size() == 1 ? " " : "s ") + frameListText(outside) +
                     (outside.size() == 1 ? " is" : " are") + " not in shot " + std::to_string(k + 1) + " (frames " +
                     range + "), the shot the 3D stages use (shape.shot \"" + (choice.empty() ? "longest" : choice) +
                     "\"" + (choice.empty() || choice == "longest" ? ", the longest" : "") + "); " + fitJson + " has " +
                     std::to_string(shots.size()) + " shots: " + describeShots(shots) +
                     (other != k
                          ? ". To make frame " + std::to_string(outside.front()) + ", take its shot with --shot " +
                                std::to_string(other + 1) + " (or --set 'shape.shot=\"" + std::to_string(other + 1) +
                                "\"'); else give frames within " + range
                          : ". Give frames within " + range));
}

/// A stage's stamp: what its outputs were made from. `inputs` are the stamps (or file
/// identities) of what it reads; its settings are the scene sections it depends on
/// (sceneSectionsOf), so no stage can miss a section.
json stageStamp(const json& sceneJson, const std::string& stage, const json& inputs) {
    return {{"stage", stage}, {"inputs", inputs}, {"settings", stageSettings(sceneJson, stage)}};
}

/// The segment and fit stages' stamps (the fit's holds the segmentation's).
json segmentStamp(const Scene& scene, const json& sceneJson) {
    return stageStamp(sceneJson, "segment", {{"clip", fileIdentity(scene.footagePath)}});
}
json fitStampOf(const json& sceneJson, const json& segStamp) {
    return stageStamp(sceneJson, "fit", {{"segment", segStamp}});
}

/// Stamp check, work, stamp, timing: the bookkeeping every stage shares. Whole-folder work is
/// done inside the run lock's folder section (one run at a time).
///
/// --force alone redoes every stage. With --frames or --only it redoes exactly the frames and
/// stages asked for (the analysis stages, the other stages and the other frames are kept, and
/// run only when out of date as without --force).
class StageRunner {
public:
    StageRunner(RunSummary& summary, const RunOptions& options, RunLock* lock)
        : summary_(summary), options_(options), lock_(lock) {}

    /// --force of the whole run: no --frames, no --only.
    bool forceAll() const { return options_.force && options_.frames.empty() && options_.only.empty(); }
    /// Whether --force redoes stage `name`: a per-frame stage (or compare) among --only, an
    /// analysis stage only with forceAll.
    bool forced(const std::string& name) const {
        const bool perFrameStage =
            name == "plate" || name == "cache" || name == "render" || name == "preview" || name == "compare";
        return perFrameStage ? options_.force && options_.wants(name) : forceAll();
    }
    /// The frames --frames selected (a per-frame stage may make more: the auto-framing anchor,
    /// which --force leaves alone unless it was selected).
    void setSelectedFrames(std::vector<int> frames) { selected_ = std::move(frames); }

    /// A stage that writes its folder as a whole: skipped when its stamp matches and `problem`
    /// (if given: why its outputs are not whole, "" when they are) finds nothing; else, with a
    /// warning naming the problem, the stamp is cleared, `work` runs and the stamp is written
    /// after all its outputs. Returns true when it was skipped.
    bool whole(const std::string& name, const std::string& dir, const json& stamp, const std::function<void()>& work,
               const std::function<std::string()>& problem = {}) {
        RunLock::FolderSection section(lock_);
        const auto t0 = Clock::now();
        RunSummary::Stage st{name, dir};
        bool skip = !forced(name) && stampMatches(dir, stamp);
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
    /// `work` gets the frames of `frames` that lack any of `files` (and, when the stage is forced,
    /// the selected ones) as a frame spec; skipped when none does.
    void perFrame(const std::string& name, const std::string& dir, const json& stamp, const std::vector<FrameFile>& files,
                  const std::vector<int>& frames, const std::function<void(const std::string&)>& work,
                  const std::function<std::string(std::string)>& adjust = {}) {
        const auto t0 = Clock::now();
        RunSummary::Stage st{name, dir};
        {
            RunLock::FolderSection section(lock_);  // a reset removes every run's frames
            startFrameStage(dir, stamp, files, forceAll());
        }
        std::string todo;
        if (forced(name)) {
            // Each forced frame is written again under a temporary name and renamed over the old
            // one, so a run stopped half-way still leaves every frame whole.
            std::vector<int> redo;
            for (int f : frames)
                if (std::binary_search(selected_.begin(), selected_.end(), f) ||
                    !framesToDo(name, {f}, dir, files).empty())
                    redo.push_back(f);
            todo = frameListText(redo);
        } else {
            todo = framesToDo(name, frames, dir, files);
        }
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
    const RunOptions& options_;
    RunLock* lock_;
    std::vector<int> selected_;
};

}  // namespace

namespace {

std::string segmentReportPath(const std::string& segDir) { return (fs::path(segDir) / "segment_report.json").string(); }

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
    // The view is made to put the funnel's foot and top on their rows; its horizon is where the
    // ground would be. A few rows off is the fit's noise, more says the view is not the footage's.
    const double off = std::abs(m.horizonRow - v.horizonRow), allowed = std::max(5.0, 0.02 * v.imageHeight);
    if (v.horizonRow >= 0 && off > allowed) {
        char b[512];
        std::snprintf(b, sizeof b,
                      "matched camera: its horizon is at row %.0f where the footage's is at row %.0f (%.0f rows apart, "
                      "more than %.0f): the view that puts the funnel's foot and top on their rows (the funnel %.0f m "
                      "away) does not see the ground where the footage does; camera.match_fov_deg (%g), "
                      "camera.match_height_m (%g) and shape.funnel_height_m (%g) set that view",
                      m.horizonRow, v.horizonRow, off, allowed, m.distanceMeters, scene.match.fovDegrees,
                      scene.match.cameraHeightMeters, scene.cache.shape.funnelHeightMeters);
        logWarn(b);
    }
    return m;
}

/// Warnings when the silhouettes the 3D stages are made from are tiny: frames of this run
/// (`frames`, clip frames) against the median of their shot, and the shot against another shot
/// (segment_report.json's areas). A funnel of a few pixels still fits well and shows little.
void warnOnSmallSilhouettes(const std::string& fitJson, const std::string& segDir, const std::string& choice,
                            const std::vector<int>& frames) {
    const FitSequence fit = readFitJson(fitJson);
    const std::vector<Shot> shots = shotsOf(fit);
    const fs::path reportPath = segmentReportPath(segDir);
    std::error_code ec;
    if (shots.empty() || !fs::exists(reportPath, ec)) return;
    std::map<int, double> area;
    try {
        const json report = json::parse(readTextFile(reportPath.string()));
        for (const json& f : report.at("frames"))
            if (!f.value("no_funnel", false)) area[f.at("frame").get<int>()] = f.value("area", 0.0);
    } catch (const json::exception&) {
        return;  // a report without areas: nothing to compare
    }
    std::vector<double> median(shots.size(), 0);
    for (size_t i = 0; i < shots.size(); ++i) {
        std::vector<double> a;
        for (int f = shots[i].first; f <= shots[i].last; ++f)
            if (const auto it = area.find(f); it != area.end()) a.push_back(it->second);
        if (a.empty()) continue;
        std::nth_element(a.begin(), a.begin() + a.size() / 2, a.end());
        median[i] = a[a.size() / 2];
    }
    constexpr double kSmall = 0.25;  // a quarter of the area: half the size across
    const size_t k = chooseShot(shots, choice, fitJson);
    const std::string shotName = "shot " + std::to_string(k + 1) + " (frames " + std::to_string(shots[k].first) + "-" +
                                 std::to_string(shots[k].last) + ")";
    std::vector<int> small;
    int smallest = 0;
    for (int f : frames)
        if (const auto it = area.find(f); it != area.end() && it->second < kSmall * median[k]) {
            small.push_back(f);
            if (!smallest || it->second < area[smallest]) smallest = f;
        }
    char b[640];
    if (!small.empty()) {
        std::snprintf(b, sizeof b,
                      "frame %d's silhouette is tiny: %.0f px against a median of %.0f px over %s, which the 3D stages "
                      "use; the funnel of %s %s is a few pixels across and shows little however well it fits (the "
                      "frames of the shot where it is larger make more)",
                      smallest, area[smallest], median[k], shotName.c_str(), small.size() == 1 ? "frame" : "frames",
                      frameListText(small).c_str());
        logWarn(b);
    }
    const size_t big = size_t(std::max_element(median.begin(), median.end()) - median.begin());
    if (big == k || !(median[k] < kSmall * median[big])) return;
    std::snprintf(b, sizeof b,
                  "%s, which the 3D stages use (shape.shot \"%s\"), has small silhouettes: a median of %.0f px "
                  "against %.0f px in shot %zu (frames %d-%d); --shot %zu takes shot %zu",
                  shotName.c_str(), choice.empty() ? "longest" : choice.c_str(), median[k], median[big], big + 1,
                  shots[big].first, shots[big].last, big + 1, big + 1);
    logWarn(b);
}

/// "12.6 G", "232 M", "28 k", "900".
std::string voxelCount(double n) {
    char b[32];
    if (n >= 1e9) std::snprintf(b, sizeof b, "%.1f G", n / 1e9);
    else if (n >= 1e6) std::snprintf(b, sizeof b, "%.0f M", n / 1e6);
    else if (n >= 1e3) std::snprintf(b, sizeof b, "%.0f k", n / 1e3);
    else std::snprintf(b, sizeof b, "%.0f", n);
    return b;
}

/// "3.6 TB", "1.2 GB", "808 MB", "2.0 MB", "200 kB".
std::string gigabytes(double bytes) {
    char b[32];
    if (bytes >= 1e12) std::snprintf(b, sizeof b, "%.1f TB", bytes / 1e12);
    else if (bytes >= 1e9) std::snprintf(b, sizeof b, "%.1f GB", bytes / 1e9);
    else if (bytes >= 1e7) std::snprintf(b, sizeof b, "%.0f MB", bytes / 1e6);
    else if (bytes >= 1e6) std::snprintf(b, sizeof b, "%.1f MB", bytes / 1e6);
    else std::snprintf(b, sizeof b, "%.0f kB", bytes / 1e3);
    return b;
}

/// Before the cache bakes: its frames' voxels and files estimated (estimateFrame), the largest
/// frame and the run's disk logged; past cache.disk_budget_gb a warning, past ten times it or
/// the disk's free space (for the frames still to write) a refusal, both with the keys that
/// make the frames smaller.
void checkCacheDisk(const CacheOptions& cache, const FitSequence& seq, const std::vector<int>& runFrames,
                    const std::string& todo) {
    const std::vector<int> toWrite = parseFrameSpec(todo, 1 << 30, "the cache's frames");
    std::vector<const FitFrame*> run;
    for (const FitFrame& f : seq.frames)
        if (std::binary_search(runFrames.begin(), runFrames.end(), f.frame)) run.push_back(&f);
    if (run.empty()) return;
    // Every frame's analytic estimate (the shell's whole band), scaled by what the first, middle
    // and last frames measured on a sample of their leaves (the noise leaves part of it empty).
    constexpr size_t kSampleLeaves = 4000;
    double measured = 0, analytic = 0, density = 0, vel = 0;
    std::vector<size_t> sampled{0, run.size() / 2, run.size() - 1};
    sampled.erase(std::unique(sampled.begin(), sampled.end()), sampled.end());
    for (const size_t i : sampled) {
        const FrameContext ctx = makeFrameContext(cache, seq, *run[i]);
        const FrameEstimate a = estimateFrame(cache, ctx), m = sampleFrameEstimate(cache, ctx, kSampleLeaves);
        measured += m.diskBytes;
        analytic += a.diskBytes;
        density += a.densityVoxels > 0 ? m.densityVoxels / a.densityVoxels : 0;
        vel += a.velVoxels > 0 ? m.velVoxels / a.velVoxels : 0;
    }
    const double ratio = analytic > 0 ? measured / analytic : 1;
    double total = 0, written = 0, shot = 0;
    FrameEstimate largest;
    int largestFrame = 0;
    for (const FitFrame& f : seq.frames) {
        FrameEstimate e = estimateFrame(cache, makeFrameContext(cache, seq, f));
        e.diskBytes *= ratio;
        shot += e.diskBytes;
        if (!std::binary_search(runFrames.begin(), runFrames.end(), f.frame)) continue;
        e.densityVoxels *= density / double(sampled.size());
        e.velVoxels *= vel / double(sampled.size());
        total += e.diskBytes;
        if (std::binary_search(toWrite.begin(), toWrite.end(), f.frame)) written += e.diskBytes;
        if (e.diskBytes > largest.diskBytes || !largestFrame) {
            largest = e;
            largestFrame = f.frame;
        }
    }
    char frame[256];
    std::snprintf(frame, sizeof frame, "frame %d: about %s density and %s vel voxels, %s on disk", largestFrame,
                  voxelCount(largest.densityVoxels).c_str(), voxelCount(largest.velVoxels).c_str(),
                  gigabytes(largest.diskBytes).c_str());
    const std::string all = "the run's " + std::to_string(run.size()) + " cache frame" + (run.size() == 1 ? "" : "s") +
                            " would take about " + gigabytes(total) + " on disk";
    logInfo("cache: the largest " + std::string(frame) + "; " + all +
            (run.size() < seq.frames.size() ? " (all " + std::to_string(seq.frames.size()) +
                                                  " frames of the sequence: about " + gigabytes(shot) + ")"
                                            : ""));
    char keys[256];
    std::snprintf(keys, sizeof keys,
                  "a larger cache.voxel_size_m (now %g m: twice it keeps a quarter to an eighth of the voxels), a "
                  "thinner cache.band_voxels (now %g) or fewer frames (--frames) make it smaller",
                  cache.voxelSizeMeters, cache.bandVoxels);
    const double budget = cache.diskBudgetGB * 1e9, limit = 10 * budget;
    std::error_code ec;
    const fs::space_info space = fs::space(cache.outDir, ec);
    const double free = ec ? -1 : double(space.available);
    if (total > limit)
        throw ResourceError(all + " (the largest " + frame + "), past the limit of " + gigabytes(limit) +
                            " (10x cache.disk_budget_gb = " + gigabytes(budget) + "): " + keys +
                            "; a larger cache.disk_budget_gb raises the limit");
    if (free >= 0 && written > free)
        throw ResourceError(all + ", of which the " + std::to_string(toWrite.size()) + " frames to write " +
                            gigabytes(written) + " (the largest " + frame + "), more than the " + gigabytes(free) +
                            " free on the disk of " + cache.outDir + ": " + keys);
    if (total > budget)
        logWarn("cache: " + all + " (the largest " + frame + "), over cache.disk_budget_gb = " + gigabytes(budget) +
                ": " + keys + "; a larger cache.disk_budget_gb silences this");
}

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
/// frame's silhouette, cloud-base and ground rows and the clip's look (segment/look.json). The
/// deck's colour is read from the frame's clean plate (`cleanPattern`, when it is on disk): the
/// storm base the camera saw without the funnel in front of it. Frames are read as they are
/// baked (the cache bakes one frame after another).
std::function<std::unique_ptr<ColourField>(const FrameContext&, const std::string&)> plateColourOf(
    Footage& footage, const std::string& segDir, const FootageCameras& cameras, const FootageProjection& projection,
    const std::string& cleanPattern) {
    auto rows = std::make_shared<std::map<int, PlateRows>>(readPlateRows(segmentReportPath(segDir)));
    const PlateLook look = clipLook(segDir);
    // The frame last read (the funnel's and the layers' Cd of a frame share it).
    struct Plate {
        int frame = -1;
        ImageF image, clean;
        Mask silhouette;
    };
    auto last = std::make_shared<Plate>();
    auto overlay = std::make_shared<const Mask>(readOverlayMask(segDir));
    return [&footage, segDir, cameras, projection, look, rows, last, cleanPattern, overlay](
               const FrameContext& ctx, const std::string& volume) -> std::unique_ptr<ColourField> {
        if (ctx.empty) return nullptr;
        if (footage.frameNumbers().empty()) return nullptr;
        // An extended frame's source frame; the clip's nearest (a held frame past its ends).
        const int f = clipFrameFor(ctx.frame, footage.frameNumbers(), cameras.plateFrames);
        const std::string sil = framePath(segDir, "silhouette", f, "png");
        if (!fs::exists(sil)) return nullptr;
        if (last->frame != f) {
            last->image = decodeSrgbImage(footage.read(f));
            // A logo or a counter burnt in is no colour of the storm's: the plate across it.
            fillOverlay(last->image, *overlay);
            last->silhouette = readMask(sil);
            const std::string clean = cleanPattern.empty() ? "" : render::expandFramePattern(cleanPattern, f);
            last->clean = !clean.empty() && fs::exists(clean) ? render::readPlateExr(clean) : ImageF{};
            if (!last->clean.empty() && (last->clean.width() != last->image.width() ||
                                         last->clean.height() != last->image.height()))
                throw InputError(clean + ": the clean plate is " + std::to_string(last->clean.width()) + "x" +
                                 std::to_string(last->clean.height()) + ", frame " + std::to_string(f) + " of the clip " +
                                 std::to_string(last->image.width()) + "x" + std::to_string(last->image.height()));
            last->frame = f;
        }
        const PlateRows r = rows->count(f) ? rows->at(f) : PlateRows{};
        PlateColourOptions po;
        const VolumeLayer* layer = findVolumeLayer(volume);
        po.funnel = volume == kFunnelVolume || (layer && layer->colourAsFunnel());
        if (const auto it = cameras.motion.find(f); it != cameras.motion.end()) po.toFrame = it->second;
        const ImageF& picture = !po.funnel && !last->clean.empty() ? last->clean : last->image;
        return std::make_unique<PlateColour>(picture, last->silhouette, projection, look, r.cloudBase, r.ground, f, po);
    };
}

/// The scene as the per-frame stages use it, for their stamps. Under the matched view the
/// render's and the preview's size and camera are the footage's whatever the scene says: a key
/// the view overrides, given, is named in a warning with the value used, and changing it redoes
/// nothing. The budgets only refuse or warn, so they are stamped at their defaults.
json perFrameSceneJson(const Scene& scene, const std::optional<render::MatchedCamera>& matched,
                       const FitSequence& seq) {
    const Scene defaults;
    Scene used = scene;
    used.cache.memoryBudgetGB = defaults.cache.memoryBudgetGB;
    used.cache.diskBudgetGB = defaults.cache.diskBudgetGB;
    if (!matched) return used.toJson();
    used.render.width = used.preview.width = seq.imageWidth;
    used.render.height = used.preview.height = seq.imageHeight;
    used.render.camera = matched->camera;
    const json given = scene.toJson(), plain = defaults.toJson(), eff = used.toJson();
    std::vector<std::pair<std::string, std::string>> keys;  // section, key
    for (const char* section : {"render", "preview"})
        for (const char* key : {"width", "height"}) keys.emplace_back(section, key);
    for (const auto& [key, value] : given.at("camera").items())
        if (key.rfind("match_", 0) != 0) keys.emplace_back("camera", key);
    std::string list;
    for (const auto& [section, key] : keys) {
        const json& v = given.at(section).at(key);
        if (plain.contains(section) && plain.at(section).contains(key) && plain.at(section).at(key) == v) continue;
        list += (list.empty() ? "" : ", ") + section + "." + key + "=" + v.dump() + " (uses " +
                eff.at(section).at(key).dump() + ")";
    }
    if (!list.empty())
        logWarn("the matched view (camera.match_footage) renders and previews at the fit's image size, " +
                std::to_string(seq.imageWidth) + "x" + std::to_string(seq.imageHeight) +
                ", through the footage's camera, so it overrides " + list +
                ": these keys count only with camera.match_footage=false");
    return eff;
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

/// Each enabled layer's VDB sequence in the cache folder `dir`: name, pattern.
std::vector<std::pair<std::string, std::string>> layerPatternsOf(const LayerSettings& layers, const std::string& dir) {
    std::vector<std::pair<std::string, std::string>> out;
    for (const VolumeLayer* layer : enabledLayers(layers))
        out.emplace_back(layer->name(), (fs::path(dir) / layer->filePattern()).string());
    return out;
}

/// The render stage's job for the cache's frames: the footage's camera motion followed by the
/// matched view (an extended frame's is the reference's) and its plate, seen through the camera
/// that filmed it. `renderOptions` already holds the matched camera and size.
render::RenderJob renderStageJob(const Scene& scene, const FitSequence& seq, const RunSummary& summary,
                                 const std::optional<render::MatchedCamera>& matched, const FootageCameras& cameras,
                                 const render::RenderOptions& renderOptions, const std::string& cleanPlate) {
    render::RenderJob job;
    job.vdb = summary.cachePattern;
    for (const auto& [name, pattern] : summary.layerPatterns) job.volumes.push_back(pattern);
    if (matched) {  // the ground seen in the footage, projected through its camera
        job.plate = scene.footagePath;
        job.plateWidth = seq.imageWidth;
        job.plateCamera = matched->camera;
        if (!cameras.extended) job.viewMotion = cameras.motion;
        job.plateFrames = cameras.plateFrames;
        job.plateMotion = cameras.motion;
        job.motionWidth = seq.imageWidth;
        job.cleanPlate = cleanPlate;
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

/// What run's stages hand on to the ones after them: the scene, the stage runner and the summary,
/// the analysis's outputs (the motion fit and its stamp), and the per-frame stages' plan (the
/// shot, its frames, the matched view, the cameras that filmed it, the stamps, the layers'
/// in-cloud fractions).
struct RunContext {
    RunContext(const Scene& s, const RunOptions& o, const json& j, StageRunner& st, RunSummary& su)
        : scene(s), options(o), sceneJson(j), stages(st), summary(su) {}
    const Scene& scene;
    const RunOptions& options;
    const json& sceneJson;
    StageRunner& stages;
    RunSummary& summary;
    std::unique_ptr<Footage> footage;
    std::string segDir;
    std::string motionFit;  ///< fit.json, or the extension's long.json
    json motionStamp;
    // The per-frame stages' plan (planFrameStages).
    std::string shot;
    FitSequence seq;  ///< the motion fit's chosen shot, stabilised
    std::vector<int> frames, cacheFrames;
    std::optional<render::MatchedCamera> matched;
    FootageCameras cameras;
    json stageJson, cacheStamp;
    InCloudFractions inCloud;
    FitSequence filmed;       ///< the shot that filmed the frames (its cameras: to_reference)
    bool plate = false;       ///< the clean plate is made (and used) by this run
    std::string platePattern; ///< plate/clean.####.exr when `plate`
    json plateStamp;          ///< null without the clean plate
    /// The clip's frames as the analysis pass decoded them (8-bit, working size), kept for the
    /// clean plate so it needs no decoding pass of its own; empty when that pass did not run.
    std::map<int, Image<uint8_t>> heldFrames;
};

/// Render, preview and compare: per-frame EXR stages over the cache's frames, then the report.
/// `inCloud`: the cache's inCloudFraction, for the preview's layers.
void runViewStages(RunContext& c) {
    const Scene& scene = c.scene;
    const RunOptions& options = c.options;
    const json& sceneJson = c.stageJson;
    const json& cacheStamp = c.cacheStamp;
    const json& motionStamp = c.motionStamp;
    const FitSequence& seq = c.seq;
    const std::vector<int>& frames = c.frames;
    StageRunner& stages = c.stages;
    RunSummary& summary = c.summary;
    const std::optional<render::MatchedCamera>& matched = c.matched;
    const FootageCameras& cameras = c.cameras;
    const InCloudFractions& inCloud = c.inCloud;
    const bool extended = scene.extendFrames > 0;
    std::vector<int> allFrames;  // every frame of the stages, whichever this run makes
    for (const FitFrame& f : seq.frames) allFrames.push_back(f.frame);
    json renderStamp, previewStamp;
    std::optional<render::RenderJob> renderJob;  // compare's hero views render its cache alike
    render::RenderOptions renderOptions = scene.render;
    preview::PreviewOptions previewOptions = scene.preview;
    applyPlateLook(scene, matched.has_value(), summary.silhouettes, renderOptions, previewOptions);
    if (matched) {
        // The footage's own view, at the fit's image size; the preview's funnel through its pinhole.
        applyMatchedView(*matched, seq, renderOptions, previewOptions);
        previewOptions.shape.projection = matched->projection;
        previewOptions.shape.keepFitTop = deckHidesFitTop(scene.preview.layers);
        // The plate as the render has it: its ground projected from the footage, its layers
        // coloured by the cache's rule for each layer's Cd (with the segmentation's rows).
        previewOptions.plate.footagePath = scene.footagePath;
        previewOptions.plate.workingWidth = seq.imageWidth;
        previewOptions.plate.camera = matched->camera;
        previewOptions.plate.cleanPattern = c.platePattern;
        previewOptions.plate.background = renderOptions.background;
        if (scene.previewEnabled) {
            previewOptions.plate.look = clipLook(summary.silhouettes);
            if (fs::exists(segmentReportPath(summary.silhouettes)))
                previewOptions.plate.rows = readPlateRows(segmentReportPath(summary.silhouettes));
        }
    }
    if (scene.renderEnabled && options.wants("render") && !summary.cachePattern.empty()) {
        const std::string dir = stageDir(scene, "render");
        renderStamp = stageStamp(sceneJson, "render",
                                 {{"cache", cacheStamp},
                                  {"matched", matched ? matchedStamp(*matched) : json()},
                                  {"plate", c.plateStamp}});
        render::RenderJob job = renderStageJob(scene, seq, summary, matched, cameras, renderOptions, c.platePattern);
        renderJob = job;
        StageMovie movie(renderOptions.aovs.movie, dir, frames, allFrames, renderStamp, stages.forced("render"));
        stages.perFrame("render", dir, renderStamp, exrFiles(renderOptions.aovs), frames, [&](const std::string& todo) {
            job.frames = todo;
            job.options.aovs.movie = movie.inProcess(todo, frames);
            render::renderSequence(job);
        });
        movie.finish(job.out, frames, job.movieFps, renderOptions.aovs.movieCrf);
        summary.renderPattern = job.out;
        if (movie.made) summary.renderMovie = movie.path;
    }
    if (scene.previewEnabled && options.wants("preview")) {
        const std::string dir = stageDir(scene, "preview");
        previewStamp = stageStamp(sceneJson, "preview",
                                  {{"motion", motionStamp},
                                   {"matched", matched ? matchedStamp(*matched) : json()},
                                   {"plate", c.plateStamp},
                                   {"background", render::backgroundNames()(renderOptions.background)}});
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
        StageMovie movie(p.aovs.movie, dir, frames, allFrames, previewStamp, stages.forced("preview"));
        stages.perFrame("preview", dir, previewStamp, exrFiles(p.aovs), frames, [&](const std::string& todo) {
            p.frames = todo;
            preview::PreviewOptions run = p;
            run.aovs.movie = movie.inProcess(todo, frames);
            preview::runPreview(run);
        });
        movie.finish(p.out, frames, seq.fps > 0 ? seq.fps : 24, p.aovs.movieCrf);
        summary.previewPattern = p.out;
        if (movie.made) summary.previewMovie = movie.path;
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
            if (renderJob && (scene.compareHeroViews || scene.compareTurntable)) {
                job.heroRender = *renderJob;
                if (!scene.compareHeroViews) job.heroTurns.clear();
                job.heroSamples = scene.compareHeroSamples;
                job.turntable = scene.compareTurntable;
                job.turntableFrames = scene.compareTurntableFrames;
            }
            std::error_code ec;  // an earlier run's movies go (they are written again when wanted)
            for (const char* m : {"preview_vs_render.mp4", "input_vs_render.mp4", "turntable.mp4"})
                fs::remove(fs::path(dir) / m, ec);
            if (!extended) {
                job.footage = scene.footagePath;
                job.silhouettes = summary.silhouettes;
            }
            preview::runCompare(job);
        });
        for (const char* m : {"preview_vs_render.mp4", "input_vs_render.mp4", "turntable.mp4"})
            if ((scene.compareMovie || std::string(m) == "turntable.mp4") && fs::exists(fs::path(dir) / m))
                summary.compareMovies.push_back((fs::path(dir) / m).string());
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

namespace {

/// plannedFrames; `quiet`: no warning when the shot is not known yet (the run's own claim).
std::vector<int> plannedFramesOf(const Scene& scene, const RunOptions& options, bool quiet) {
    std::vector<int> frames;
    if (!scene.renderVdb.empty()) {
        const std::string spec = options.frames.empty() ? scene.renderFrames : options.frames;
        if (spec.empty() || spec == "all")
            throw UsageError("the frames of a render.vdb scene cannot be planned: set render.frames or give --frames");
        return parseFrameSpec(spec, 1 << 30, "render.vdb");
    }
    if (scene.extendFrames > 0) {
        for (int f = 1; f <= scene.extendFrames; ++f) frames.push_back(f);
        return selectFrames(frames, options.frames, "the scene's output frames");
    }
    // The 3D stages make the frames of one shot, which the fit finds: its frames when the fit
    // on disk is the one this run would make.
    const json sceneJson = scene.toJson();
    const std::string fitDir = stageDir(scene, "fit"), fitJson = (fs::path(fitDir) / "fit.json").string();
    if (stampMatches(fitDir, fitStampOf(sceneJson, segmentStamp(scene, sceneJson))) && fs::exists(fitJson)) {
        for (const FitFrame& f : readFitShot(fitJson, scene.cache.shape.shot).frames) frames.push_back(f.frame);
        return selectShotFrames(frames, options.frames, fitJson, scene.cache.shape.shot);
    }
    if (scene.synthetic) {  // made (again, if its settings changed) by the footage stage
        frames = parseFrameSpec(scene.footage.frames, scene.synthetic->frames, scene.footagePath);
    } else {
        frames = Footage(scene.footagePath, scene.footage).frameNumbers();
    }
    // A synthetic clip without cuts is one shot; any other clip may be several.
    if (!quiet && !(scene.synthetic && scene.synthetic->cutEvery == 0))
        logWarn("the shots of " + scene.footagePath + " are found by the fit, which has not run with these " +
                "settings in " + scene.outputDir + " yet: these are the footage's frames, of which the 3D stages " +
                "make one shot's (run --prepare first, then --list-frames, for that shot's frames)");
    return selectFrames(frames, options.frames, "the scene's output frames");
}

}  // namespace

std::vector<int> plannedFrames(const Scene& scene, const RunOptions& options) {
    return plannedFramesOf(scene, options, false);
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
    claim.allFrames = options.frames.empty() || options.prepare;
    if (!claim.allFrames) {
        claim.frames = plannedFramesOf(scene, options, true);
        claim.frameSpec = options.frames;
    }
    return claim;
}

}  // namespace

namespace {

/// The most bytes of 8-bit frames the clean plate holds in memory (RunContext::heldFrames, and
/// the frames it makes).
constexpr double kHeldFrameBytes = 1e9;

/// 1. Footage (synthetic footage made on first use), 2. segmentation and 3. the fit from one
/// decoding pass, 4. the extension: each a whole stage.
void runAnalysisStages(RunContext& c) {
    const Scene& scene = c.scene;
    const json& sceneJson = c.sceneJson;
    StageRunner& stages = c.stages;
    RunSummary& summary = c.summary;
    if (scene.synthetic) {
        const std::string dir = stageDir(scene, "footage");
        stages.whole("footage", dir, stageStamp(sceneJson, "footage", json::object()),
                     [&] { writeSynthClip(dir, *scene.synthetic); }, [&] { return footageProblem(scene); });
    }
    summary.footage = scene.footagePath;

    // Segmentation and fit are sequential over frames, so each is one stage.
    c.footage = std::make_unique<Footage>(scene.footagePath, scene.footage);
    Footage& footage = *c.footage;
    c.segDir = stageDir(scene, "segment");
    const std::string& segDir = c.segDir;
    const std::string fitDir = stageDir(scene, "fit");
    const json segStamp = segmentStamp(scene, sceneJson);
    const json fitStamp = fitStampOf(sceneJson, segStamp);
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
    // The frames for the clean plate, from the same pass, when it may be made and they fit in
    // memory (else it decodes what it needs).
    const bool plateMayRun = scene.plate.enabled && (scene.matchFootageCamera ||
                                                     (!c.options.only.empty() && c.options.wants("plate")));
    const double heldBytes = double(footage.frameNumbers().size()) * footage.width() * footage.height() * 3;
    if (plateMayRun && heldBytes <= kHeldFrameBytes)
        fitJob.onFrame = [&c](int f, const Image<uint8_t>& rgb) { c.heldFrames[f] = rgb; };
    const bool segSkipped = stages.whole(
        "segment", segDir, segStamp,
        [&] {
            ensureOutputDir(fitDir);
            clearStamp(fitDir);
            // With the clip's look (segment/look.json: sky, ground, deck and funnel colours, the
            // lit side), measured on frames of the same pass: the matched view's sky, and what
            // compare measures against.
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

    // Extension to any length with video-texture loops (optional).
    c.motionFit = summary.fitJson;
    c.motionStamp = fitStamp;
    if (scene.extendFrames > 0) {
        const std::string dir = stageDir(scene, "extend");
        const json stamp = stageStamp(sceneJson, "extend", {{"fit", fitStamp}});
        c.motionFit = (fs::path(dir) / "long.json").string();
        stages.whole("extend", dir, stamp, [&] {
            const FitSequence fitted = readFitShot(summary.fitJson, scene.cache.shape.shot);
            const ExtendResult ext = extendSequence(fitted, scene.extendFrames, scene.extend);
            writeExtendJson(c.motionFit, ext, summary.fitJson);
        }, [&] { return wholeFileProblem(c.motionFit); });
        c.motionStamp = stamp;
    }
    summary.motionFit = c.motionFit;
}

/// The per-frame stages' plan: the shot the 3D stages use (stabilised) and its selected frames,
/// the matched view, the cameras that filmed the shot, the stamps and the layers' in-cloud parts.
void planFrameStages(RunContext& c, bool needCache) {
    const Scene& scene = c.scene;
    const RunOptions& options = c.options;
    c.shot = shotChoice(scene);
    c.seq = readFitShot(c.motionFit, c.shot);
    std::vector<int> frames;
    for (const FitFrame& f : c.seq.frames) frames.push_back(f.frame);
    frames = scene.extendFrames > 0 ? selectFrames(frames, options.frames, c.motionFit)
                                    : selectShotFrames(frames, options.frames, c.summary.fitJson, c.shot);
    if (options.prepare) frames.clear();  // stage folders readied, no frame rendered
    c.stages.setSelectedFrames(frames);
    if (!frames.empty())  // an extension's frames are not the clip's: its shot alone is compared
        warnOnSmallSilhouettes(c.summary.fitJson, c.segDir, scene.cache.shape.shot,
                               scene.extendFrames > 0 ? std::vector<int>{} : frames);
    // An auto-framed render camera frames the sequence's first frame on disk, whichever frames a
    // process renders: that frame is baked first (by --prepare on a farm), so every chunk and
    // every resumed run frames the same one.
    c.cacheFrames = frames;
    const bool autoFramed = scene.renderEnabled && !scene.matchFootageCamera && scene.render.camera.autoFrame;
    if (autoFramed && options.wants("render") && !c.seq.frames.empty()) {
        const int first = c.seq.frames.front().frame;
        if (c.cacheFrames.empty() || c.cacheFrames.front() != first) c.cacheFrames.insert(c.cacheFrames.begin(), first);
    }
    c.frames = std::move(frames);
    // The footage's view: the cache's funnel is built through its pinhole, so it is an input.
    if (scene.matchFootageCamera && !c.seq.frames.empty())
        c.matched = matchFootageView(scene, c.seq, c.summary.silhouettes);
    // The cameras that filmed the shot, which the matched view follows (an extension plays
    // frames of the shot the fit chose).
    const FitSequence shotSeq = filmedShot(scene, c.summary.fitJson, c.seq);
    c.filmed = shotSeq;
    c.cameras = footageCameras(shotSeq, c.motionFit, scene.extendFrames > 0);
    c.stageJson = perFrameSceneJson(scene, c.matched, c.seq);
    // The clean plate: asked for (--only plate), or used by the render (its ground and
    // background) or by the deck's Cd, which need the matched view.
    const bool onlyPlate = !options.only.empty() && options.wants("plate");
    bool cloudLayer = false;  // a layer coloured by the cloud's rule (the deck) takes the clean plate
    for (const VolumeLayer* layer : enabledLayers(scene.cache.layers)) cloudLayer |= !layer->colourAsFunnel();
    const bool deckColour = scene.cacheEnabled && needCache && cloudLayer && scene.cache.plateColour;
    const bool rendered = scene.renderEnabled && options.wants("render");
    c.plate = scene.plate.enabled && (onlyPlate || (c.matched && (deckColour || rendered)));
    if (c.plate) {
        c.platePattern = (fs::path(stageDir(scene, "plate")) / "clean.####.exr").string();
        c.plateStamp = stageStamp(c.sceneJson, "plate", {{"motion", c.motionStamp}});
    }
    c.cacheStamp = stageStamp(c.stageJson, "cache",
                              {{"motion", c.motionStamp}, {"matched", c.matched ? matchedStamp(*c.matched) : json()}});
    if (c.plate && c.matched && deckColour) c.cacheStamp["inputs"]["plate"] = c.plateStamp;
    // The funnel the silhouettes followed up into the cloud band stays uncovered by the layers:
    // one set of fractions for the cache's layers and the preview's.
    const bool cacheLayers = scene.cacheEnabled && needCache && !enabledLayers(scene.cache.layers).empty();
    const bool previewLayers =
        scene.previewEnabled && options.wants("preview") && !enabledLayers(scene.preview.layers).empty();
    if (cacheLayers || previewLayers) c.inCloud = inCloudFractions(c.segDir, shotSeq, c.cameras);
}

/// The clean plate of every clip frame the cache's and the render's frames show (an extended
/// frame's source frame), plate/clean.####.exr by clip frame, linear: the median of the shot's
/// sample frames through the camera track, inpainted where the funnel never leaves
/// (track/clean_plate.h).
void runPlateStage(RunContext& c) {
    const std::string dir = stageDir(c.scene, "plate");
    const std::vector<int>& clipFrames = c.footage->frameNumbers();
    std::vector<int> frames;
    if (!clipFrames.empty())
        for (int f : c.cacheFrames) frames.push_back(clipFrameFor(f, clipFrames, c.cameras.plateFrames));
    std::sort(frames.begin(), frames.end());
    frames.erase(std::unique(frames.begin(), frames.end()), frames.end());
    c.stages.perFrame("plate", dir, c.plateStamp, {{"clean", "exr"}}, frames, [&](const std::string& todo) {
        const auto t0 = Clock::now();
        std::map<int, Affine2> toReference;
        std::vector<int> shotFrames;
        for (const FitFrame& f : c.filmed.frames) {
            toReference[f.frame] = f.viewToReference;
            shotFrames.push_back(f.frame);
        }
        const auto silhouette = [&](int f) { return readMask(framePath(c.segDir, "silhouette", f, "png")); };
        const auto cameraOf = [&](int f) {
            const auto it = toReference.find(f);
            return it == toReference.end() ? Affine2{} : it->second;
        };
        const std::vector<int> samples = cleanPlateSampleFrames(shotFrames, c.scene.plate.samples);
        const std::vector<int> targets = parseFrameSpec(todo, clipFrames.back(), "the clean plate's frames");
        // The frames as 8 bits: those the analysis pass held, the others from one decoding pass
        // (rounded to 8 bits alike, so a frame's plate is the same either way). Frames to make
        // too many to hold come in a second pass.
        std::map<int, Image<uint8_t>>& held = c.heldFrames;
        const bool holdTargets =
            double(targets.size()) * c.footage->width() * c.footage->height() * 3 <= kHeldFrameBytes;
        std::vector<int> decode;
        for (int f : samples)
            if (!held.count(f)) decode.push_back(f);
        if (holdTargets)
            for (int f : targets)
                if (!held.count(f)) decode.push_back(f);
        std::sort(decode.begin(), decode.end());
        decode.erase(std::unique(decode.begin(), decode.end()), decode.end());
        if (!decode.empty()) {
            auto stream = c.footage->stream(decode);
            int f = 0;
            ImageF img;
            while (stream->next(f, img)) held[f] = toBytes(img);
        }
        CleanPlateMaker maker(c.scene.plate);
        maker.setOverlay(readOverlayMask(c.segDir));
        for (int f : samples) maker.addSample(f, linearFromSrgbBytes(held.at(f)), silhouette(f), cameraOf(f));
        const double sampled = since(t0);
        std::mutex mutex;
        CleanPlateStats total;
        int made = 0;
        const auto makeFrame = [&](int f, const Image<uint8_t>& rgb) {
            throwIfInterrupted();
            CleanPlateStats st;
            const ImageF clean = maker.make(f, linearFromSrgbBytes(rgb), silhouette(f), cameraOf(f), &st);
            render::writePlateExr(framePath(dir, "clean", f, "exr"), clean, f);
            const std::lock_guard<std::mutex> lock(mutex);
            total.removed += st.removed;
            total.fromFrames += st.fromFrames;
            total.inpainted += st.inpainted;
            ++made;
        };
        if (holdTargets) {
            // Each frame's plate is its own work (the samples are shared, read-only).
            tbb::parallel_for(size_t(0), targets.size(), [&](size_t i) { makeFrame(targets[i], held.at(targets[i])); });
        } else {
            auto stream = c.footage->stream(targets);
            int f = 0;
            ImageF img;
            while (stream->next(f, img)) makeFrame(f, toBytes(img));
        }
        char b[256];
        std::snprintf(b, sizeof b,
                      "plate: %d clean frame%s in %.2f s (samples %.2f s): of %zu pixels removed, %.0f%% from other "
                      "frames, %.0f%% inpainted",
                      made, made == 1 ? "" : "s", since(t0), sampled, total.removed,
                      total.removed ? 100.0 * double(total.fromFrames) / double(total.removed) : 0.0,
                      total.removed ? 100.0 * double(total.inpainted) / double(total.removed) : 0.0);
        logInfo(b);
    });
    c.heldFrames.clear();
    c.summary.platePattern = c.platePattern;
}

/// 5. The VDB cache, frame by frame: an interrupted run resumes at the first missing frame.
void runCacheStage(RunContext& c) {
    const Scene& scene = c.scene;
    const std::string dir = stageDir(scene, "cache");
    CacheOptions cache = scene.cache;
    cache.fitPath = c.motionFit;
    cache.shape.shot = c.shot;
    cache.outDir = dir;
    if (c.matched) cache.shape.projection = c.matched->projection, cache.shape.keepFitTop = deckHidesFitTop(cache.layers);
    if (c.matched && cache.plateColour)
        cache.colourOf = plateColourOf(*c.footage, c.segDir, c.cameras, c.matched->projection, c.platePattern);
    const std::vector<const VolumeLayer*> layers = enabledLayers(cache.layers);
    if (!layers.empty()) cache.inCloudFraction = c.inCloud;
    std::vector<FrameFile> files{{cache.prefix, "vdb"}};
    if (cache.nanovdb) files.push_back({cache.prefix, "nvdb"});
    for (const VolumeLayer* layer : layers) {
        files.push_back({layer->name(), "vdb"});
        if (cache.nanovdb) files.push_back({layer->name(), "nvdb"});
    }
    if (cache.mesh) files.push_back({"funnel", "obj"});
    const std::vector<int>& cacheFrames = c.cacheFrames;
    c.stages.perFrame(
        "cache", dir, c.cacheStamp, files, cacheFrames,
        [&](const std::string& todo) {
            checkCacheDisk(cache, c.seq, cacheFrames, todo);
            cache.frames = todo;
            writeCache(cache);
        },
        [&](std::string todo) {
            if (todo.empty() && cache.mesh && !cacheFrames.empty() &&
                !controlPointsList(fs::path(dir) / "control_points.json", cacheFrames))
                todo = std::to_string(cacheFrames.back());  // redoing one frame rebuilds the file
            return todo;
        });
    c.summary.cacheDir = dir;
    c.summary.cachePattern = (fs::path(dir) / (cache.prefix + ".####.vdb")).string();
    c.summary.layerPatterns = layerPatternsOf(cache.layers, dir);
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
    {
        // Written when it changed only: a run that redoes some frames touches nothing else.
        const std::string resolved = (fs::path(scene.outputDir) / "scene.resolved.json").string();
        const std::string text = sceneJson.dump(2) + "\n";
        std::error_code ec;
        if (!fs::exists(resolved, ec) || readTextFile(resolved) != text) writeTextFileAtomic(resolved, text);
    }
    if (!scene.renderVdb.empty()) {
        analysis.reset();
        return renderExistingVdb(scene, options);
    }
    RunSummary summary;
    StageRunner stages(summary, options, &lock);
    RunContext c(scene, options, sceneJson, stages, summary);
    runAnalysisStages(c);
    analysis.reset();  // the per-frame stages take the folder section only to reset a stage

    // The motion fit, its output frames and the shape settings are shared by every later stage.
    const bool needCache = options.wants("cache") || options.wants("render");
    if (!(options.wants("preview") || options.wants("plate") || (scene.cacheEnabled && needCache))) return summary;
    planFrameStages(c, needCache);
    if (c.plate) runPlateStage(c);
    c.heldFrames.clear();
    if (scene.cacheEnabled && needCache) runCacheStage(c);
    runViewStages(c);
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
    summary.layerPatterns = layerPatternsOf(scene.cache.layers, cacheDir);
    v.job = renderStageJob(scene, v.seq, summary, matched, cameras, renderOptions,
                           scene.plate.enabled ? (fs::path(stageDir(scene, "plate")) / "clean.####.exr").string() : "");
    v.matched = matched.has_value();
    v.handheld = matched && !cameras.extended && !cameras.motion.empty();
    v.fps = v.seq.fps > 0 ? v.seq.fps : 24;
    v.layerPatterns = summary.layerPatterns;
    v.fitJson = summary.motionFit;
    return v;
}

}  // namespace tornado
