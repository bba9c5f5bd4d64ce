// Benchmarks of the VDB cache: bake throughput in active voxels per second (with the pure fBm
// evaluation rate beside it, so the overhead is visible), bytes per active voxel on disk, and
// seconds per frame at the default resolution (1 m voxels, 400 m funnel).
#include <benchmark/benchmark.h>
#include <unistd.h>

#include <ctime>
#include <filesystem>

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

void BM_BakeDensity(benchmark::State& state) {
    Setup s;
    s.options.density.fbm.octaves = double(state.range(0));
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
BENCHMARK(BM_BakeDensity)->Arg(4)->Unit(benchmark::kMillisecond)->UseRealTime()->MinTime(2.0);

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

}  // namespace

BENCHMARK_MAIN();
