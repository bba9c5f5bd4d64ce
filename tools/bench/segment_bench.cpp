// Segmentation per frame at the working size: the real clip's first 48 frames at 480x270 when
// ../shared/footage is there (else the synthetic clip at 480x270), decoded once. Times the
// luminance (the pass frames get before they wait for the calibration), one frame's
// segmentation in order (the temporal prior carried from frame to frame), and both on one core
// (`--benchmark_filter`, `taskset -c 0` for one core as the README's figures).
#include <benchmark/benchmark.h>

#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "tornado/footage/footage.h"
#include "tornado/segment/segmenter.h"
#include "tornado/synth/synth_clip.h"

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

}  // namespace
}  // namespace tornado

BENCHMARK_MAIN();
