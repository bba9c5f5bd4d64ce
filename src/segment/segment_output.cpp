// segmentFootage (the clip loop) and writeSegmentOutputs (silhouettes, report, histogram).
#include <nlohmann/json.hpp>
#include <sys/mman.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <deque>
#include <filesystem>
#include <map>
#include <memory>
#include <new>
#include <utility>

#include "tornado/core/atomic_file.h"
#include "tornado/core/background_writer.h"
#include "tornado/core/frame_range.h"
#include "tornado/core/image_io.h"
#include "tornado/core/interrupt.h"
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

nlohmann::json overlayJson(const OverlayResult& o) {
    nlohmann::json boxes = nlohmann::json::array();
    for (size_t i = 0; i < o.boxes.size(); ++i) boxes.push_back({{"box", o.boxes[i]}, {"kind", o.kinds[i]}});
    return {{"pixels", o.pixels},
            {"frames_compared", o.framesCompared},
            {"mask", o.mask.empty() ? nlohmann::json(nullptr) : nlohmann::json("overlay_mask.png")},
            {"boxes", boxes}};
}

nlohmann::json optionsJson(const SegmentOptions& o) {
    nlohmann::json j = {{"polarity", polarityNames()(o.polarity)},
                        {"histogram_frames", o.histogramFrames},
                        {"open_radius", o.openRadius},
                        {"close_radius", o.closeRadius},
                        {"temporal", o.temporal},
                        {"follow_into_cloud", o.followIntoCloud},
                        {"overlay", {{"enabled", o.overlay.enabled}, {"boxes", o.overlay.boxes},
                                     {"sample_frames", o.overlay.sampleFrames}}}};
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

/// Memory for the frames that wait for the calibration, mapped in chunks (4 MB, doubling to
/// 32 MB) with MAP_POPULATE: the kernel fills a chunk's pages in one go, far cheaper than
/// faulting them in page by page (docs/benchmarks.md), and the waiting frames are most of the
/// fresh memory a fit touches. Released when the wait is over.
class HoldArena {
public:
    HoldArena() = default;
    HoldArena(const HoldArena&) = delete;
    HoldArena& operator=(const HoldArena&) = delete;
    ~HoldArena() { release(); }
    /// Copies `bytes` bytes from `data` into the arena; returns where.
    void* keep(const void* data, size_t bytes) {
        const size_t rounded = (bytes + 63) & ~size_t(63);
        if (chunks_.empty() || used_ + rounded > chunks_.back().second) {
            const size_t size = std::max(rounded, chunks_.empty() ? kFirstChunk : std::min(2 * chunks_.back().second, kMaxChunk));
            void* p = mmap(nullptr, size, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS | MAP_POPULATE, -1, 0);
            if (p == MAP_FAILED) throw std::bad_alloc();
            chunks_.emplace_back(p, size);
            used_ = 0;
        }
        void* p = static_cast<char*>(chunks_.back().first) + used_;
        used_ += rounded;
        std::memcpy(p, data, bytes);
        return p;
    }
    void release() {
        for (const auto& [p, size] : chunks_) munmap(p, size);
        chunks_.clear();
        used_ = 0;
    }

private:
    static constexpr size_t kFirstChunk = size_t(4) << 20, kMaxChunk = size_t(32) << 20;
    std::vector<std::pair<void*, size_t>> chunks_;
    size_t used_ = 0;
};

/// A decoded frame waiting for the calibration (in a HoldArena): what segmentation and the
/// pictures need of it.
struct HeldFrame {
    int frame = 0;
    const float* luminance = nullptr;  // width * height
    const uint8_t* display = nullptr;  // width * height * 3, or null
};

/// An image of w x h x channels samples copied from `data`.
template <class T>
Image<T> imageFrom(const T* data, int w, int h, int channels) {
    Image<T> img(w, h, channels);
    std::memcpy(img.data().data(), data, img.data().size() * sizeof(T));
    return img;
}

/// The static overlays of the held frames (up to options.sampleFrames of them, evenly spread),
/// handed to the segmenter before any frame is segmented.
void findOverlay(Segmenter& seg, const std::deque<HeldFrame>& held, const OverlayOptions& options, int w, int h) {
    std::vector<int> numbers;
    for (const HeldFrame& x : held) numbers.push_back(x.frame);
    const std::vector<int> picked = evenlySpaced(numbers, options.sampleFrames);
    std::vector<ImageF> frames;
    for (const HeldFrame& x : held)
        if (std::binary_search(picked.begin(), picked.end(), x.frame)) frames.push_back(imageFrom(x.luminance, w, h, 1));
    std::vector<const ImageF*> ptrs;
    for (const ImageF& f : frames) ptrs.push_back(&f);
    OverlayResult r = detectOverlay(ptrs, options, w, h);
    if (!r.boxes.empty()) {
        std::string boxes;
        for (size_t i = 0; i < r.boxes.size(); ++i)
            boxes += (i ? ", " : "") + r.kinds[i] + " " + std::to_string(r.boxes[i][0]) + "," + std::to_string(r.boxes[i][1]) +
                     "-" + std::to_string(r.boxes[i][2]) + "," + std::to_string(r.boxes[i][3]);
        logInfo("segment: static overlay, " + std::to_string(r.pixels) + " pixels kept out of every region (" + boxes +
                "); overlay_mask.png shows them");
    }
    seg.setOverlay(r.mask);
    seg.report().overlay = std::move(r);
}

}  // namespace

SegmentReport segmentFootage(Footage& footage, const SegmentOptions& options,
                             const std::function<void(SegmentedFrame&&)>& sink, bool keepDisplay, SegmentTimes* times,
                             const std::vector<int>& keepImages,
                             const std::function<bool(const SegmentedFrame&)>& startsShot) {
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
    const int w = footage.width(), h = footage.height();
    HoldArena arena;
    std::deque<HeldFrame> held;
    std::map<int, ImageF> keptImages;  // of held frames in keepImages
    size_t decoded = 0;
    bool calibrated = false;
    auto segmentOne = [&](int frame, ImageF&& luminance, Image<uint8_t>&& display, ImageF&& image) {
        throwIfInterrupted();
        auto t0 = Clock::now();
        SegmentedFrame out;
        out.frame = frame;
        fillOverlay(luminance, seg.report().overlay.mask);
        out.mask = seg.segmentLuminance(luminance, frame, &out.info);
        out.luminance = std::move(luminance);
        out.display = std::move(display);
        out.image = std::move(image);
        t.segment += since(t0);
        if (startsShot && startsShot(out) && seg.lastUsedHistory()) {
            // A cut: this frame is a new shot's first, segmented as if it were the clip's first.
            t0 = Clock::now();
            out.mask = seg.segmentAgainCold(out.luminance, frame, &out.info);
            t.segment += since(t0);
        }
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
        ImageF luminance = Segmenter::luminanceOf(rgb);
        TORNADO_CHECK(luminance.width() == w && luminance.height() == h);
        Image<uint8_t> display = keepDisplay ? toBytes(rgb) : Image<uint8_t>();
        const bool keepImage = std::binary_search(keepImages.begin(), keepImages.end(), f);
        if (calibrated) {
            t.prepare += since(t0);
            segmentOne(f, std::move(luminance), std::move(display), keepImage ? std::move(rgb) : ImageF());
            continue;
        }
        if (keepImage) keptImages[f] = std::move(rgb);
        held.push_back({f, static_cast<const float*>(arena.keep(luminance.data().data(), luminance.data().size() * sizeof(float))),
                        keepDisplay ? static_cast<const uint8_t*>(arena.keep(display.data().data(), display.data().size()))
                                    : nullptr});
        t.prepare += since(t0);
        if (!samples.empty() && f != samples.back()) continue;
        t0 = Clock::now();
        findOverlay(seg, held, options.overlay, w, h);
        std::vector<ImageF> sampleLuminances;
        for (const HeldFrame& x : held)
            if (std::binary_search(samples.begin(), samples.end(), x.frame)) {
                sampleLuminances.push_back(imageFrom(x.luminance, w, h, 1));
                fillOverlay(sampleLuminances.back(), seg.report().overlay.mask);
            }
        std::vector<const ImageF*> lums;
        for (const ImageF& l : sampleLuminances) lums.push_back(&l);
        seg.calibrateLuminance(lums, samples);
        calibrated = true;
        t.segment += since(t0);
        logInfo(std::string("segment: threshold ") + fmt3(seg.report().threshold) +
                (seg.report().manualThreshold ? " (manual)" : " (Otsu over " + std::to_string(samples.size()) + " frames)"));
        for (; !held.empty(); held.pop_front()) {
            const HeldFrame& x = held.front();
            ImageF image;
            if (auto it = keptImages.find(x.frame); it != keptImages.end()) image = std::move(it->second);
            segmentOne(x.frame, imageFrom(x.luminance, w, h, 1),
                       x.display ? imageFrom(x.display, w, h, 3) : Image<uint8_t>(), std::move(image));
        }
        keptImages.clear();
        arena.release();
    }
    TORNADO_CHECK_EQ(decoded, frames.size());
    progress.finish();
    t.decodeWait = stream->waitSeconds();
    t.decode = stream->decodeSeconds();
    t.resample = stream->resampleSeconds();
    if (times) *times = t;
    return seg.report();
}

std::function<bool(const SegmentedFrame&)> cameraCutTest(const TrackOptions& options) {
    auto tracker = std::make_shared<CameraTracker>(options);
    return [tracker](const SegmentedFrame& f) { return tracker->add(f.frame, f.luminance, f.mask).shotStart; };
}

SegmentResult segmentFootage(Footage& footage, const SegmentOptions& options) {
    SegmentResult result;
    result.report = segmentFootage(
        footage, options,
        [&](SegmentedFrame&& f) {
            result.frames.push_back(f.frame);
            result.masks.push_back(std::move(f.mask));
        },
        false, nullptr, {}, options.temporal ? cameraCutTest() : nullptr);
    result.options = options;
    return result;
}

Mask readOverlayMask(const std::string& dir) {
    const std::filesystem::path p = std::filesystem::path(dir) / "overlay_mask.png";
    if (!std::filesystem::exists(p)) return Mask();
    return readMask(p.string());
}

std::vector<int> lowConfidenceFrames(const SegmentReport& report) {
    std::vector<int> out;
    for (const SegmentFrameInfo& f : report.frames)
        if (f.lowConfidence) out.push_back(f.frame);
    return out;
}

std::string lowConfidenceWarning(const SegmentReport& report, const std::string& clip) {
    const std::vector<int> low = lowConfidenceFrames(report);
    if (low.empty()) return "";
    return std::string(low.size() == 1 ? "frame " : "frames ") + frameRangesText(low) + " of " + clip +
           ": the silhouette found is not bounded by sky or has too little contrast (confidence below " + fmt3(kMinSegmentConfidence) +
           ", in segment_report.json): taken as no funnel; fit holds them from their neighbours";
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
                          {"in_cloud_rows", f.inCloudRows},
                          {"confidence", f.confidence},
                          {"no_funnel", f.noFunnel},
                          {"low_confidence", f.lowConfidence}});
    }
    nlohmann::json candidates = nlohmann::json::array();
    for (const SegmentReport::Candidate& c : r.candidates)
        candidates.push_back({{"polarity", polarityNames()(c.polarity)},
                              {"threshold_method", thresholdRuleNames()(c.rule)},
                              {"threshold", c.threshold},
                              {"mean_confidence", c.confidence}});
    nlohmann::json j = {{"format", "tornadovdb-segment-report"},
                        {"version", 1},
                        {"tool_version", TORNADO_VERSION},
                        {"threshold", r.threshold},
                        {"threshold_method", r.manualThreshold ? "manual" : thresholdRuleNames()(r.rule)},
                        {"polarity", polarityNames()(r.polarity)},
                        {"calibration_candidates", candidates},
                        {"histogram_frames", r.histogramFrames},
                        {"histogram", r.histogram},
                        {"options", optionsJson(options)},
                        {"frame_count", r.frames.size()},
                        {"no_funnel_frames", noFunnel},
                        {"overlay", overlayJson(r.overlay)},
                        {"frames", frames}};
    writeTextFileAtomic((std::filesystem::path(dir) / "segment_report.json").string(), j.dump(2) + "\n");
    if (!r.overlay.mask.empty()) writeMask((std::filesystem::path(dir) / "overlay_mask.png").string(), r.overlay.mask);

    const std::string label = std::string(r.manualThreshold ? "manual " : "Otsu ") + fmt3(r.threshold);
    const ImageF plot = plotHistogram("luminance histogram of " + std::to_string(r.histogramFrames.size()) +
                                          " sampled frames",
                                      r.histogram, 0.0, 1.0, 640, 320, {PlotMarker{r.threshold, label}});
    writeImage8((std::filesystem::path(dir) / "histogram.png").string(), plot);
}

}  // namespace tornado
