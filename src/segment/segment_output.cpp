// segmentFootage (the clip loop) and writeSegmentOutputs (silhouettes, report, histogram).
#include <nlohmann/json.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <deque>
#include <filesystem>

#include "tornado/core/atomic_file.h"
#include "tornado/core/background_writer.h"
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

namespace {

using Clock = std::chrono::steady_clock;
double since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

/// A decoded frame waiting for the calibration: what segmentation and the pictures need of it.
struct HeldFrame {
    int frame = 0;
    ImageF luminance;
    Image<uint8_t> display;
};

}  // namespace

SegmentReport segmentFootage(Footage& footage, const SegmentOptions& options,
                             const std::function<void(SegmentedFrame&&)>& sink, bool keepDisplay, SegmentTimes* times) {
    SegmentTimes t;
    Segmenter seg(options);
    const std::vector<int>& frames = footage.frameNumbers();
    // The calibration frames are spread over the frames that may be held until the last of
    // them is decoded: the whole selection when it fits. A held frame is counted with its 8-bit
    // RGB whether or not it is kept, so `segment` and `fit` calibrate on the same frames.
    const size_t perFrame = size_t(footage.width()) * size_t(footage.height()) * (sizeof(float) + 3);
    const size_t holdable = std::max<size_t>(size_t(std::max(1, options.histogramFrames)), options.calibrationHoldBytes / perFrame);
    const std::vector<int> window(frames.begin(), frames.begin() + std::ptrdiff_t(std::min(frames.size(), holdable)));
    const std::vector<int> samples = evenlySpaced(window, options.histogramFrames);
    if (window.size() < frames.size())
        logInfo("segment: the " + std::to_string(frames.size()) + " frames cannot all wait for the calibration (" +
                std::to_string((options.calibrationHoldBytes + (size_t(1) << 20) - 1) >> 20) +
                " MB at most): calibrating on frames spread over " + std::to_string(window.front()) + "-" +
                std::to_string(window.back()));
    std::unique_ptr<FrameStream> stream = footage.stream();
    Progress progress("segment", frames.size());
    std::deque<HeldFrame> held;
    size_t decoded = 0;
    bool calibrated = false;
    auto segmentOne = [&](HeldFrame&& h) {
        auto t0 = Clock::now();
        SegmentedFrame out;
        out.frame = h.frame;
        out.mask = seg.segmentLuminance(h.luminance, h.frame, &out.info);
        out.display = std::move(h.display);
        t.segment += since(t0);
        const SegmentFrameInfo info = out.info;
        t0 = Clock::now();
        sink(std::move(out));
        t.sink += since(t0);
        progress.done("frame " + std::to_string(info.frame) +
                      (info.noFunnel ? " no funnel" : " area " + std::to_string(info.area)) + " threshold " +
                      fmt3(info.threshold));
    };
    for (;;) {
        int f = 0;
        ImageF rgb;
        if (!stream->next(f, rgb)) break;
        ++decoded;
        auto t0 = Clock::now();
        HeldFrame h{f, Segmenter::luminanceOf(rgb), keepDisplay ? toBytes(rgb) : Image<uint8_t>()};
        t.prepare += since(t0);
        if (calibrated) {
            segmentOne(std::move(h));
            continue;
        }
        held.push_back(std::move(h));
        if (!samples.empty() && f != samples.back()) continue;
        t0 = Clock::now();
        std::vector<const ImageF*> lums;
        for (const HeldFrame& x : held)
            if (std::binary_search(samples.begin(), samples.end(), x.frame)) lums.push_back(&x.luminance);
        seg.calibrateLuminance(lums, samples);
        calibrated = true;
        t.segment += since(t0);
        logInfo(std::string("segment: threshold ") + fmt3(seg.report().threshold) +
                (seg.report().manualThreshold ? " (manual)" : " (Otsu over " + std::to_string(samples.size()) + " frames)"));
        for (; !held.empty(); held.pop_front()) segmentOne(std::move(held.front()));
    }
    TORNADO_CHECK_EQ(decoded, frames.size());
    progress.finish();
    t.decodeWait = stream->waitSeconds();
    t.decode = stream->decodeSeconds();
    t.resample = stream->resampleSeconds();
    if (times) *times = t;
    return seg.report();
}

SegmentResult segmentFootage(Footage& footage, const SegmentOptions& options) {
    SegmentResult result;
    result.report = segmentFootage(
        footage, options,
        [&](SegmentedFrame&& f) {
            result.frames.push_back(f.frame);
            result.masks.push_back(std::move(f.mask));
        },
        false);
    result.options = options;
    return result;
}

void writeSilhouette(const std::string& dir, int frame, const Mask& mask) {
    writeMask(framePath(dir, "silhouette", frame, "png"), mask, kFastPngLevel);
}

void writeSegmentOutputs(const std::string& dir, const SegmentResult& result) {
    ensureOutputDir(dir);
    TORNADO_CHECK_EQ(result.frames.size(), result.masks.size());
    {
        BackgroundWriter writer;
        for (size_t i = 0; i < result.frames.size(); ++i)
            writer.submit([&, i] { writeSilhouette(dir, result.frames[i], result.masks[i]); });
        writer.wait();
    }
    writeSegmentReport(dir, result.report, result.options);
}

void writeSegmentReport(const std::string& dir, const SegmentReport& r, const SegmentOptions& options) {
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
                        {"options", optionsJson(options)},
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
