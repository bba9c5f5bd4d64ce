// Fit-stage benchmarks at 320x240, Ns = 20: the fast O(rows) XOR cost against the per-pixel
// reference (ratio in the counters), and ms per frame of a warm-started fit.
#include <benchmark/benchmark.h>

#include <chrono>
#include <vector>

#include "tornado/fit/fitter.h"
#include "tornado/fit/xor_cost.h"
#include "tornado/synth/synth_clip.h"

namespace tornado {
namespace {

constexpr int kWidth = 320, kHeight = 240, kFrames = 12;

struct Fixture {
    std::vector<Mask> masks;
    std::vector<FunnelParams> fits;  // fits[i] = fit of frame i (warm chain)
    Fixture() {
        SynthOptions so;
        so.width = kWidth;
        so.height = kHeight;
        so.frames = kFrames;
        std::vector<int> frames;
        for (int f = 1; f <= kFrames; ++f) {
            masks.push_back(renderSynthFrame(so, f).truth);
            frames.push_back(f);
        }
        const FitSequence seq = fitSequence(masks, frames, FitOptions{});
        for (const FitFrame& f : seq.frames) fits.push_back(f.params);
    }
    static const Fixture& get() {
        static const Fixture fixture;
        return fixture;
    }
};

// Seconds per call of `fn`, repeated until ~50 ms have passed.
template <class F>
double secondsPerCall(F&& fn) {
    using clock = std::chrono::steady_clock;
    int n = 0;
    const auto t0 = clock::now();
    double elapsed = 0;
    do {
        for (int i = 0; i < 16; ++i) fn();
        n += 16;
        elapsed = std::chrono::duration<double>(clock::now() - t0).count();
    } while (elapsed < 0.05);
    return elapsed / n;
}

// Fast cost per evaluation; counters carry the reference's time and the speed-up, measured in
// the same run on the same mask and parameters.
void BM_XorCostFast(benchmark::State& state) {
    const Fixture& fx = Fixture::get();
    const XorCost cost(fx.masks[5]);
    const std::vector<double> v = fx.fits[4].pack();
    for (auto _ : state) benchmark::DoNotOptimize(cost.evaluate(v.data(), 20));
    const double fast = secondsPerCall([&] { benchmark::DoNotOptimize(cost.evaluate(v.data(), 20)); });
    const double ref = secondsPerCall([&] { benchmark::DoNotOptimize(xorCostReference(fx.masks[5], fx.fits[4])); });
    state.counters["fast_us"] = fast * 1e6;
    state.counters["reference_us"] = ref * 1e6;
    state.counters["ratio"] = ref / fast;
}
BENCHMARK(BM_XorCostFast);

void BM_XorCostReference(benchmark::State& state) {
    const Fixture& fx = Fixture::get();
    for (auto _ : state) benchmark::DoNotOptimize(xorCostReference(fx.masks[5], fx.fits[4]));
}
BENCHMARK(BM_XorCostReference)->Unit(benchmark::kMicrosecond);

// One warm-started frame: fit frame i+1 from frame i's fit (cycling through the clip).
void BM_FitFrameWarm(benchmark::State& state) {
    const Fixture& fx = Fixture::get();
    const FitOptions o;
    size_t i = 0;
    double iouSum = 0, evals = 0;
    int64_t frames = 0;
    for (auto _ : state) {
        const size_t next = i + 1;
        const FrameFitResult r = fitFrame(fx.masks[next], o, &fx.fits[i]);
        state.PauseTiming();
        iouSum += modelIoU(r.params, fx.masks[next]);
        evals += r.evaluations;
        ++frames;
        i = next + 1 < fx.masks.size() ? next : 0;
        state.ResumeTiming();
    }
    state.counters["iou"] = iouSum / double(frames);
    state.counters["evaluations"] = evals / double(frames);
}
BENCHMARK(BM_FitFrameWarm)->Unit(benchmark::kMillisecond);

// The first frame: hierarchical cold fit from the mask (Ns = 5 -> 10 -> 20).
void BM_FitFrameCold(benchmark::State& state) {
    const Fixture& fx = Fixture::get();
    const FitOptions o;
    for (auto _ : state) benchmark::DoNotOptimize(fitFrame(fx.masks[0], o).cost);
}
BENCHMARK(BM_FitFrameCold)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace tornado

BENCHMARK_MAIN();
