// Benchmarks of the VDB cache: bake throughput in active voxels per second (with the pure fBm
// evaluation rate beside it, so the overhead is visible), bytes per active voxel on disk, and
// seconds per frame at the default resolution (1 m voxels, 400 m funnel). The bake runs with the
// default (culled) density evaluation and, for comparison, with DensityEval::Baseline, the reference
// evaluation (same voxels): BM_BakeDensityVsBaseline interleaves the two and prints the ratio.
#include <benchmark/benchmark.h>
#include <unistd.h>

#include <chrono>
#include <ctime>
#include <filesystem>
#include <vector>

#include <tbb/task_arena.h>

#include "tornado/fields/cloud_deck.h"
#include "tornado/fields/noise.h"
#include "tornado/fit/fit_io.h"
#include "tornado/vdb/vdb_cache.h"

namespace fs = std::filesystem;
using namespace tornado;

namespace {

FitSequence benchSequence() {
    FitSequence seq;
    seq.imageWidth = 480;
    seq.imageHeight = 360;
    seq.fps = 24;
    seq.segments = 4;
    FitFrame f;
    f.frame = 12;
    f.params.x = 240;
    f.params.y = 320;
    f.params.height = 200;
    f.params.left = {-12, -15, -21, -29, -40};
    f.params.right = {12, 15, 21, 29, 40};
    seq.frames.push_back(f);
    return seq;
}

struct Setup {
    CacheOptions options;
    FrameContext ctx;
    Setup() {
        options.fitPath = "bench";
        options.outDir = (fs::temp_directory_path() / ("tornadovdb_bench_" + std::to_string(getpid()))).string();
        const FitSequence seq = benchSequence();
        ctx = makeFrameContext(options, seq, seq.frames[0]);
    }
};

void BM_FbmNoise(benchmark::State& state) {
    FbmParams p;
    p.octaves = double(state.range(0));
    const Fbm f(p, 1);
    float x = 0.1f, acc = 0;
    for (auto _ : state) {
        for (int i = 0; i < 4096; ++i) {
            acc += f(x, 0.37f * x, 1.3f - x);
            x += 0.0137f;
        }
        benchmark::DoNotOptimize(acc);
    }
    state.counters["fbm_evals_per_s"] = benchmark::Counter(double(state.iterations()) * 4096, benchmark::Counter::kIsRate);
    state.counters["noise_evals_per_s"] =
        benchmark::Counter(double(state.iterations()) * 4096 * p.octaves, benchmark::Counter::kIsRate);
}
BENCHMARK(BM_FbmNoise)->Arg(4)->Unit(benchmark::kMicrosecond);

// The same points through Fbm::evalMany (8 at a time with AVX2), as the bake's noise tables use it.
void BM_FbmNoiseBatch(benchmark::State& state) {
    FbmParams p;
    p.octaves = double(state.range(0));
    const Fbm f(p, 1);
    std::vector<float> xs(4096), ys(4096), zs(4096), out(4096);
    float x = 0.1f, acc = 0;
    for (auto _ : state) {
        for (int i = 0; i < 4096; ++i, x += 0.0137f) {
            xs[size_t(i)] = x;
            ys[size_t(i)] = 0.37f * x;
            zs[size_t(i)] = 1.3f - x;
        }
        f.evalMany(xs.data(), ys.data(), zs.data(), 4096, out.data());
        acc += out[4095];
        benchmark::DoNotOptimize(acc);
    }
    state.counters["fbm_evals_per_s"] = benchmark::Counter(double(state.iterations()) * 4096, benchmark::Counter::kIsRate);
    state.SetLabel(avx2Kernels() ? "avx2" : "portable");
}
BENCHMARK(BM_FbmNoiseBatch)->Arg(4)->Unit(benchmark::kMicrosecond);

// range(0): octaves; range(1): 1 for DensityEval::Baseline.
void BM_BakeDensity(benchmark::State& state) {
    Setup s;
    s.options.density.fbm.octaves = double(state.range(0));
    if (state.range(1)) s.options.densityEval = DensityEval::Baseline;
    size_t active = 0, evaluated = 0;
    // Process CPU time as well: on a shared machine the wall-clock rate understates the code.
    const std::clock_t cpu0 = std::clock();
    for (auto _ : state) {
        const BakedFrame b = bakeFrame(s.options, s.ctx, false);
        active += b.densityActiveVoxels();
        evaluated += b.evaluatedVoxels();
    }
    const double cpuSeconds = double(std::clock() - cpu0) / CLOCKS_PER_SEC;
    state.counters["active_voxels_per_cpu_s"] = double(active) / cpuSeconds;
    state.counters["active_voxels_per_s"] = benchmark::Counter(double(active), benchmark::Counter::kIsRate);
    state.counters["evaluated_voxels_per_s"] = benchmark::Counter(double(evaluated), benchmark::Counter::kIsRate);
    state.counters["active_voxels"] = double(active) / double(state.iterations());
}
BENCHMARK(BM_BakeDensity)
    ->ArgNames({"octaves", "baseline"})
    ->Args({4, 0})
    ->Args({4, 1})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->MinTime(2.0);

// Culled and baseline bakes of the same frame alternating in every iteration (a busy machine slows
// both alike), with the ratio; fails if their active voxel counts differ.
void BM_BakeDensityVsBaseline(benchmark::State& state) {
    Setup s;
    CacheOptions base = s.options;
    base.densityEval = DensityEval::Baseline;
    double wall[2] = {0, 0}, cpu[2] = {0, 0};
    size_t active = 0;
    for (auto _ : state) {
        size_t count[2] = {0, 0};
        for (int k = 0; k < 2; ++k) {
            const auto t0 = std::chrono::steady_clock::now();
            const std::clock_t c0 = std::clock();
            const BakedFrame b = bakeFrame(k == 0 ? s.options : base, s.ctx, false);
            cpu[k] += double(std::clock() - c0) / CLOCKS_PER_SEC;
            wall[k] += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
            count[k] = b.densityActiveVoxels();
        }
        if (count[0] != count[1]) state.SkipWithError("culled and baseline bakes activate different voxels");
        active += count[0];
    }
    state.counters["culled_active_voxels_per_s"] = double(active) / wall[0];
    state.counters["baseline_active_voxels_per_s"] = double(active) / wall[1];
    state.counters["speedup"] = wall[1] / wall[0];
    state.counters["cpu_speedup"] = cpu[1] / cpu[0];
}
BENCHMARK(BM_BakeDensityVsBaseline)->Unit(benchmark::kMillisecond)->UseRealTime()->MinTime(4.0);

void BM_FrameBakeAndWrite(benchmark::State& state) {
    Setup s;
    fs::create_directories(s.options.outDir);
    double bytes = 0, voxels = 0;
    const std::clock_t cpu0 = std::clock();
    for (auto _ : state) {
        const BakedFrame b = bakeFrame(s.options, s.ctx);
        const CacheFrameStats st = writeFrameFiles(s.options, s.ctx, b);
        bytes = double(st.fileBytes);
        voxels = double(st.densityVoxels);
    }
    state.counters["cpu_s_per_frame"] = double(std::clock() - cpu0) / CLOCKS_PER_SEC / double(state.iterations());
    state.counters["bytes_per_active_voxel"] = bytes / voxels;
    state.counters["file_MB"] = bytes / 1e6;
    state.counters["density_voxels"] = voxels;
    fs::remove_all(s.options.outDir);
}
BENCHMARK(BM_FrameBakeAndWrite)->Unit(benchmark::kMillisecond)->UseRealTime()->MinTime(3.0);

// The storm deck's cost: the default frame baked and written with the deck (deck.####.vdb beside
// tornado.####.vdb) and without it, alternating in every iteration (a busy machine slows both
// alike); issue 12 asks with/without <= 1.5. Fails if the two bakes' funnels differ.
void BM_FrameDeckCost(benchmark::State& state) {
    Setup s;
    fs::create_directories(s.options.outDir);
    CacheOptions without = s.options;
    deckParams(without.layers).enabled = false;
    double wall[2] = {0, 0}, cpu[2] = {0, 0}, bake[2] = {0, 0}, deckBytes = 0, deckVoxels = 0;
    for (auto _ : state) {
        size_t count[2] = {0, 0};
        for (int k = 0; k < 2; ++k) {
            const CacheOptions& o = k == 0 ? s.options : without;
            const auto t0 = std::chrono::steady_clock::now();
            const std::clock_t c0 = std::clock();
            const BakedFrame b = bakeFrame(o, s.ctx);
            bake[k] += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
            const CacheFrameStats st = writeFrameFiles(o, s.ctx, b);
            cpu[k] += double(std::clock() - c0) / CLOCKS_PER_SEC;
            wall[k] += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
            count[k] = b.densityActiveVoxels();
            if (k == 0 && !st.extraFiles.empty()) {
                deckBytes = double(st.extraFiles[0].bytes);
                deckVoxels = double(st.extraFiles[0].voxels);
            }
        }
        if (count[0] != count[1]) state.SkipWithError("the funnel's voxels differ with and without the deck");
    }
    const double n = double(state.iterations());
    state.counters["with_deck_s"] = wall[0] / n;
    state.counters["without_s"] = wall[1] / n;
    state.counters["ratio"] = wall[0] / wall[1];
    state.counters["cpu_ratio"] = cpu[0] / cpu[1];
    state.counters["deck_bake_s"] = (bake[0] - bake[1]) / n;
    state.counters["deck_MB"] = deckBytes / 1e6;
    state.counters["deck_voxels"] = deckVoxels;
    fs::remove_all(s.options.outDir);
}
BENCHMARK(BM_FrameDeckCost)->Unit(benchmark::kMillisecond)->UseRealTime()->MinTime(4.0);

// The deck's bake alone on one thread (its column table, candidate leaves and every leaf's
// voxels, without the tree or the file): CPU seconds a frame, and the detail's share of its voxels.
void BM_DeckBakeOneThread(benchmark::State& state) {
    Setup s;
    deckParams(s.options.layers).enabled = true;
    const auto deck = makeLayerSource(deckLayer(), frameSourceContext(s.options, s.ctx, true));
    if (!deck) {
        state.SkipWithError("no deck");
        return;
    }
    tbb::task_arena one(1);
    double voxels = -1, sum = 0;
    for (auto _ : state) {
        one.execute([&] {
            const auto baker = deck->baker(deck->voxelMeters(0), s.options.bandVoxels * deck->voxelMeters(0));
            const bool count = voxels < 0;  // the first time only
            for (const LeafOrigin& l : baker->candidateLeaves()) {
                alignas(16) float values[kLeafVoxels] = {};
                baker->addLeaf(l, values);
                sum += values[0];
                if (count)
                    for (float v : values) voxels += v > 0;
            }
        });
    }
    benchmark::DoNotOptimize(sum);
    state.counters["deck_voxels"] = voxels;
}
BENCHMARK(BM_DeckBakeOneThread)->Unit(benchmark::kMillisecond)->MinTime(3.0);

}  // namespace

BENCHMARK_MAIN();
