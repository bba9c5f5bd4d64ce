// Fit-stage benchmarks at 320x240, Ns = 20: the fast O(rows) XOR cost against the per-pixel
// reference (ratio in the counters), and ms per frame of a warm-started fit with the blockwise
// optimiser against the previous one (Nelder-Mead over all parameters, its settings), both
// timed in the same run (ratio in the counters).
#include <benchmark/benchmark.h>

#include <chrono>
#include <vector>

#include "tornado/fit/fitter.h"
#include "tornado/fit/xor_cost.h"
#include "tornado/synth/synth_clip.h"

namespace tornado {
namespace {

constexpr int kWidth = 320, kHeight = 240, kFrames = 12;

// The warm optimisers compared: the default, and the previous default's settings.
enum Variant { kBlockwise = 0, kNelderMead = 1 };

FitOptions variantOptions(int variant) {
    FitOptions o;
    if (variant == kNelderMead) {
        o.warmOptimizer = WarmOptimizer::NelderMead;
        o.warmTolerancePixels = 0.5;
    }
    return o;
}

struct Fixture {
    std::vector<Mask> masks;
    // fits[v][i] = fit of frame i by variant v's own warm chain (what it starts from in a clip)
    std::vector<FunnelParams> fits[2];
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
        for (int v : {kBlockwise, kNelderMead}) {
            const FitSequence seq = fitSequence(masks, frames, variantOptions(v));
            for (const FitFrame& f : seq.frames) fits[v].push_back(f.params);
        }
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
    const std::vector<double> v = fx.fits[kBlockwise][4].pack();
    for (auto _ : state) benchmark::DoNotOptimize(cost.evaluate(v.data(), 20));
    const double fast = secondsPerCall([&] { benchmark::DoNotOptimize(cost.evaluate(v.data(), 20)); });
    const double ref = secondsPerCall([&] { benchmark::DoNotOptimize(xorCostReference(fx.masks[5], fx.fits[kBlockwise][4])); });
    state.counters["fast_us"] = fast * 1e6;
    state.counters["reference_us"] = ref * 1e6;
    state.counters["ratio"] = ref / fast;
}
BENCHMARK(BM_XorCostFast);

void BM_XorCostReference(benchmark::State& state) {
    const Fixture& fx = Fixture::get();
    for (auto _ : state) benchmark::DoNotOptimize(xorCostReference(fx.masks[5], fx.fits[kBlockwise][4]));
}
BENCHMARK(BM_XorCostReference)->Unit(benchmark::kMicrosecond);

// Seconds per warm-started frame of `variant` over one pass through the clip.
double warmPass(const Fixture& fx, int variant) {
    const FitOptions o = variantOptions(variant);
    const auto t0 = std::chrono::steady_clock::now();
    for (size_t i = 0; i + 1 < fx.masks.size(); ++i)
        benchmark::DoNotOptimize(fitFrame(fx.masks[i + 1], o, &fx.fits[variant][i]).cost);
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() /
           double(fx.masks.size() - 1);
}

// One warm-started frame: fit frame i+1 from frame i's fit (cycling through the clip). The
// blockwise variant also times both variants in alternating passes (same run, same load) and
// reports them and their ratio.
void BM_FitFrameWarm(benchmark::State& state, int variant) {
    const Fixture& fx = Fixture::get();
    const FitOptions o = variantOptions(variant);
    size_t i = 0;
    double iouSum = 0, evals = 0, work = 0;
    int64_t frames = 0;
    for (auto _ : state) {
        const size_t next = i + 1;
        const FrameFitResult r = fitFrame(fx.masks[next], o, &fx.fits[variant][i]);
        state.PauseTiming();
        iouSum += modelIoU(r.params, fx.masks[next]);
        evals += r.evaluations;
        work += r.fullEvaluationEquivalents;
        ++frames;
        i = next + 1 < fx.masks.size() ? next : 0;
        state.ResumeTiming();
    }
    state.counters["iou"] = iouSum / double(frames);
    state.counters["evaluations"] = evals / double(frames);
    state.counters["full_eval_equiv"] = work / double(frames);  // incremental ones by their rows
    if (variant == kBlockwise) {
        double fast = 0, slow = 0;
        for (int pass = 0; pass < 4; ++pass) {
            fast += warmPass(fx, kBlockwise);
            slow += warmPass(fx, kNelderMead);
        }
        state.counters["ms"] = 1e3 * fast / 4;
        state.counters["nelder_mead_ms"] = 1e3 * slow / 4;
        state.counters["ratio"] = slow / fast;
    }
}
BENCHMARK_CAPTURE(BM_FitFrameWarm, blockwise, int(kBlockwise))->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_FitFrameWarm, previous_nelder_mead, int(kNelderMead))->Unit(benchmark::kMillisecond);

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
