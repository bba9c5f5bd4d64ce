// segmentFootage (the clip loop) and writeSegmentOutputs (silhouettes, report, histogram).
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cstdio>
#include <filesystem>

#include "tornado/core/atomic_file.h"
#include "tornado/core/image_io.h"
#include "tornado/core/log.h"
#include "tornado/footage/footage.h"
#include "tornado/plot/plot.h"
#include "tornado/segment/segmenter.h"

namespace tornado {
namespace {

// `count` frames evenly spread over the selection (all of them when it is shorter).
std::vector<int> evenlySpaced(const std::vector<int>& frames, int count) {
    if (count <= 0 || frames.empty()) return {};
    if (size_t(count) >= frames.size()) return frames;
    std::vector<int> out;
    for (int i = 0; i < count; ++i) {
        const size_t idx = count == 1 ? frames.size() / 2 : size_t(i) * (frames.size() - 1) / size_t(count - 1);
        if (out.empty() || out.back() != frames[idx]) out.push_back(frames[idx]);
    }
    return out;
}

std::string fmt3(double v) {
    char buf[32];
    std::snprintf(buf, sizeof buf, "%.3f", v);
    return buf;
}

nlohmann::json optionsJson(const SegmentOptions& o) {
    nlohmann::json j = {{"polarity", o.polarity == Polarity::Dark ? "dark" : "bright"},
                        {"histogram_frames", o.histogramFrames},
                        {"open_radius", o.openRadius},
                        {"close_radius", o.closeRadius},
                        {"temporal", o.temporal}};
    j["threshold"] = o.threshold ? nlohmann::json(*o.threshold) : nlohmann::json(nullptr);
    j["roi"] = o.roi ? nlohmann::json(*o.roi) : nlohmann::json(nullptr);
    j["ground_row"] = o.groundRow ? nlohmann::json(*o.groundRow) : nlohmann::json(nullptr);
    j["cloud_base_row"] = o.cloudBaseRow ? nlohmann::json(*o.cloudBaseRow) : nlohmann::json(nullptr);
    j["seed"] = o.seed ? nlohmann::json(*o.seed) : nlohmann::json(nullptr);
    return j;
}

}  // namespace

SegmentResult segmentFootage(Footage& footage, const SegmentOptions& options) {
    Segmenter seg(options);
    const std::vector<int>& frames = footage.frameNumbers();
    const std::vector<int> samples = evenlySpaced(frames, options.histogramFrames);
    {
        std::vector<ImageF> sampleImages;
        for (int f : samples) sampleImages.push_back(footage.read(f));
        seg.calibrate(sampleImages, samples);
    }
    logInfo(std::string("segment: threshold ") + fmt3(seg.report().threshold) +
            (seg.report().manualThreshold ? " (manual)" : " (Otsu over " + std::to_string(samples.size()) + " frames)"));
    SegmentResult result;
    Progress progress("segment", frames.size());
    for (int f : frames) {
        SegmentFrameInfo info;
        result.masks.push_back(seg.segment(footage.read(f), f, &info));
        result.frames.push_back(f);
        progress.done("frame " + std::to_string(f) +
                      (info.noFunnel ? " no funnel" : " area " + std::to_string(info.area)) + " threshold " +
                      fmt3(info.threshold));
    }
    progress.finish();
    result.report = seg.report();
    result.options = options;
    return result;
}

void writeSegmentOutputs(const std::string& dir, const SegmentResult& result) {
    ensureOutputDir(dir);
    TORNADO_CHECK_EQ(result.frames.size(), result.masks.size());
    for (size_t i = 0; i < result.frames.size(); ++i)
        writeMask(framePath(dir, "silhouette", result.frames[i], "png"), result.masks[i]);

    const SegmentReport& r = result.report;
    nlohmann::json frames = nlohmann::json::array();
    size_t noFunnel = 0;
    for (const SegmentFrameInfo& f : r.frames) {
        noFunnel += f.noFunnel;
        frames.push_back({{"frame", f.frame},
                          {"threshold", f.threshold},
                          {"cloud_base_row", f.cloudBaseRow},
                          {"ground_row", f.groundRow},
                          {"area", f.area},
                          {"no_funnel", f.noFunnel}});
    }
    nlohmann::json j = {{"format", "tornadovdb-segment-report"},
                        {"version", 1},
                        {"tool_version", TORNADO_VERSION},
                        {"threshold", r.threshold},
                        {"threshold_method", r.manualThreshold ? "manual" : "otsu"},
                        {"histogram_frames", r.histogramFrames},
                        {"histogram", r.histogram},
                        {"options", optionsJson(result.options)},
                        {"frame_count", r.frames.size()},
                        {"no_funnel_frames", noFunnel},
                        {"frames", frames}};
    writeTextFileAtomic((std::filesystem::path(dir) / "segment_report.json").string(), j.dump(2) + "\n");

    const std::string label = std::string(r.manualThreshold ? "manual " : "Otsu ") + fmt3(r.threshold);
    const ImageF plot = plotHistogram("luminance histogram of " + std::to_string(r.histogramFrames.size()) +
                                          " sampled frames",
                                      r.histogram, 0.0, 1.0, 640, 320, {PlotMarker{r.threshold, label}});
    writeImage8((std::filesystem::path(dir) / "histogram.png").string(), plot);
}

}  // namespace tornado
