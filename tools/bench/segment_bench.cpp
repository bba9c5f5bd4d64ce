// Segmentation per frame at the working size: the real clip's first 48 frames at 480x270 when
// ../shared/footage is there (else the synthetic clip at 480x270), decoded once. Times the
// luminance (the pass frames get before they wait for the calibration), one frame's
// segmentation in order (the temporal prior carried from frame to frame), and both on one core
// (`--benchmark_filter`, `taskset -c 0` for one core as docs/benchmarks.md's figures). And the camera
// track per frame (CameraTracker::add: pyramid, registration to the previous frame and to the
// shot's reference) on those frames and on a synthetic clip filmed by a moving camera.
#include <benchmark/benchmark.h>

#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "tornado/footage/footage.h"
#include "tornado/segment/segmenter.h"
#include "tornado/synth/synth_clip.h"
#include "tornado/synth/virtual_camera.h"
#include "tornado/track/camera_track.h"

namespace tornado {
namespace {

constexpr int kFrames = 48;

struct Frames {
    std::vector<ImageF> rgb, luminance;
    std::vector<int> numbers;
    std::string source;
    Frames() {
        const std::string real = TORNADO_SHARED_DIR "/footage/cone_static_1080p.mp4";
        if (std::filesystem::exists(real)) {
            FootageOptions fo;
            fo.frames = "1-" + std::to_string(kFrames);
            Footage clip(real, fo);
            std::unique_ptr<FrameStream> stream = clip.stream();
            int f = 0;
            ImageF img;
            while (stream->next(f, img)) {
                numbers.push_back(f);
                rgb.push_back(std::move(img));
            }
            source = "real clip, 480x270";
        } else {
            SynthOptions so;
            so.width = 480;
            so.height = 270;
            so.frames = kFrames;
            for (int f = 1; f <= kFrames; ++f) {
                numbers.push_back(f);
                rgb.push_back(renderSynthFrame(so, f).image);
            }
            source = "synthetic clip, 480x270 (real footage not found)";
        }
        for (const ImageF& img : rgb) luminance.push_back(Segmenter::luminanceOf(img));
    }
    static const Frames& get() {
        static const Frames frames;
        return frames;
    }
};

void BM_Luminance(benchmark::State& state) {
    const Frames& fr = Frames::get();
    size_t i = 0;
    for (auto _ : state) {
        benchmark::DoNotOptimize(Segmenter::luminanceOf(fr.rgb[i]));
        i = (i + 1) % fr.rgb.size();
    }
    state.SetLabel(fr.source);
}
BENCHMARK(BM_Luminance)->Unit(benchmark::kMillisecond);

void BM_SegmentFrame(benchmark::State& state) {
    const Frames& fr = Frames::get();
    Segmenter seg{SegmentOptions{}};
    std::vector<const ImageF*> lums;
    for (const ImageF& l : fr.luminance) lums.push_back(&l);
    seg.calibrateLuminance(lums, fr.numbers);
    size_t i = 0, area = 0;
    for (auto _ : state) {
        SegmentFrameInfo info;
        benchmark::DoNotOptimize(seg.segmentLuminance(fr.luminance[i], fr.numbers[i], &info));
        area += info.area;
        i = (i + 1) % fr.luminance.size();
    }
    state.counters["mean_area_px"] = benchmark::Counter(double(area), benchmark::Counter::kAvgIterations);
    state.SetLabel(fr.source);
}
BENCHMARK(BM_SegmentFrame)->Unit(benchmark::kMillisecond);

/// Each frame's silhouette, from one segmentation pass in order.
std::vector<Mask> masksOf(const std::vector<ImageF>& luminance, const std::vector<int>& numbers) {
    Segmenter seg{SegmentOptions{}};
    std::vector<const ImageF*> lums;
    for (const ImageF& l : luminance) lums.push_back(&l);
    seg.calibrateLuminance(lums, numbers);
    std::vector<Mask> masks;
    for (size_t i = 0; i < luminance.size(); ++i) masks.push_back(seg.segmentLuminance(luminance[i], numbers[i]));
    return masks;
}

/// Frames added in order, the clip repeated (its frame numbers kept ascending); each repeat
/// starts at a cut, as a clip's shots do.
void trackFrames(benchmark::State& state, const std::vector<ImageF>& luminance, const std::vector<Mask>& masks,
                 const std::string& label) {
    CameraTracker tracker;
    size_t i = 0;
    int frame = 0;
    for (auto _ : state) {
        benchmark::DoNotOptimize(tracker.add(++frame, luminance[i], masks[i]));
        i = (i + 1) % luminance.size();
    }
    state.counters["shots"] = double(tracker.shots().size());
    state.SetLabel(label);
}

void BM_CameraTrackFrame(benchmark::State& state) {
    const Frames& fr = Frames::get();
    static const std::vector<Mask> masks = masksOf(fr.luminance, fr.numbers);
    trackFrames(state, fr.luminance, masks, fr.source);
}
BENCHMARK(BM_CameraTrackFrame)->Unit(benchmark::kMillisecond);

void BM_CameraTrackMovingCamera(benchmark::State& state) {
    struct Clip {
        std::vector<ImageF> luminance;
        std::vector<int> numbers;
        std::vector<Mask> masks;
        Clip() {
            SynthOptions so;  // the camera of tests/track, with drifting cloud
            so.width = 480;
            so.height = 270;
            so.cloudDrift = 0.6;
            so = handheldCamera(so);
            for (int f = 1; f <= kFrames; ++f) {
                numbers.push_back(f);
                luminance.push_back(Segmenter::luminanceOf(renderSynthFrame(so, f).image));
            }
            masks = masksOf(luminance, numbers);
        }
    };
    static const Clip clip;
    trackFrames(state, clip.luminance, clip.masks, "synthetic moving camera, 480x270");
}
BENCHMARK(BM_CameraTrackMovingCamera)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace tornado

BENCHMARK_MAIN();
