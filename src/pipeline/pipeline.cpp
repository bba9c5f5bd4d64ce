#include "tornado/pipeline/pipeline.h"

#include <chrono>
#include <filesystem>

#include "tornado/core/atomic_file.h"
#include "tornado/core/error.h"
#include "tornado/core/image_io.h"
#include "tornado/core/log.h"
#include "tornado/fit/fit_outputs.h"
#include "tornado/footage/footage.h"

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

using Clock = std::chrono::steady_clock;
double since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

}  // namespace

std::string stageDir(const Scene& scene, const std::string& stage) {
    return (fs::path(scene.outputDir) / stage).string();
}

RunSummary runScene(const Scene& scene, const RunOptions& options) {
    RunSummary summary;
    ensureOutputDir(scene.outputDir);
    writeTextFileAtomic((fs::path(scene.outputDir) / "scene.resolved.json").string(), scene.toJson().dump(2) + "\n");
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
    SegmentResult seg;
    {
        RunSummary::Stage st{"segment", segDir};
        const auto t0 = Clock::now();
        if (segDone) {
            st.skipped = true;
            if (!fitDone)
                for (int f : footage.frameNumbers()) {
                    seg.frames.push_back(f);
                    seg.masks.push_back(readMask(framePath(segDir, "silhouette", f, "png")));
                }
        } else {
            ensureOutputDir(segDir);
            clearStamp(segDir);
            seg = segmentFootage(footage, scene.segment);
            writeSegmentOutputs(segDir, seg);
            writeStamp(segDir, segStamp);
        }
        st.seconds = since(t0);
        summary.stages.push_back(st);
    }
    {
        RunSummary::Stage st{"fit", fitDir};
        const auto t0 = Clock::now();
        if (fitDone) {
            st.skipped = true;
        } else {
            ensureOutputDir(fitDir);
            clearStamp(fitDir);
            Progress progress("fit", seg.frames.size());
            FitSequence seq = fitSequence(seg.masks, seg.frames, scene.fit, [&](const FitFrame& f) {
                char note[128];
                std::snprintf(note, sizeof note, "frame %d iou %.3f %.1f ms", f.frame, f.iou, f.seconds * 1e3);
                progress.done(note);
            });
            progress.finish();
            seq.fps = footage.fps();
            seq.sourceClip = scene.footagePath;
            seq.silhouetteDir = segDir;
            writeFitOutputs(fitDir, seq, seg.masks, &footage);
            writeStamp(fitDir, fitStamp);
        }
        st.seconds = since(t0);
        summary.stages.push_back(st);
    }
    return summary;
}

}  // namespace tornado
