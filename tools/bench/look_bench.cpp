// The look from the plate: what the cache pays per frame (PlateColour built once, colour() per
// voxel) and what the plate analysis and compare's look figures cost, on 480x360 synthetic frames.
// The baseline beside the lookup is the bare projection every lookup starts with.
#include <benchmark/benchmark.h>

#include <cmath>
#include <vector>

#include "tornado/look/plate_analysis.h"
#include "tornado/look/plate_colour.h"
#include "tornado/preview/look_metrics.h"
#include "tornado/synth/synth_clip.h"

using namespace tornado;

namespace {

struct Plate {
    SynthOptions options;
    SynthFrame frame = renderSynthFrame(options, 1);
    ImageF linear = decodeSrgbImage(frame.image);
    PlateLook look = analysePlate({PlateFrame{1, &frame.image, &frame.truth, double(frame.info.cloudBaseRow),
                                              double(frame.info.groundRow)}});
    FootageProjection projection;
    std::vector<Vec3> points;  ///< a 64^3 voxel grid over the view's funnel region
    Plate() {
        projection.eye = {0, 2, 1000};
        projection.focalPixels = (options.width / 2.0) / std::tan(30.0 * 3.14159265358979 / 180.0);
        projection.cx = options.width / 2.0;
        projection.cy = options.height / 2.0;
        const double halfW = 1000 * (options.width / 2.0) / projection.focalPixels;
        const double halfH = 1000 * (options.height / 2.0) / projection.focalPixels;
        for (int k = 0; k < 64; ++k)
            for (int j = 0; j < 64; ++j)
                for (int i = 0; i < 64; ++i)
                    points.push_back({halfW * (i / 32.0 - 1), halfH * (j / 32.0 - 1), 100 * (k / 32.0 - 1)});
    }
};
const Plate& plate() {
    static const Plate p;
    return p;
}

void BM_PlateColourLookup(benchmark::State& state) {
    const Plate& p = plate();
    const PlateColour field(p.linear, p.frame.truth, p.projection, p.look, p.frame.info.cloudBaseRow,
                            p.frame.info.groundRow, 1);
    for (auto _ : state) {
        double sum = 0;
        for (const Vec3& q : p.points) sum += field.colour(q).x;
        benchmark::DoNotOptimize(sum);
    }
    state.SetItemsProcessed(int64_t(state.iterations()) * int64_t(p.points.size()));
}
BENCHMARK(BM_PlateColourLookup)->Unit(benchmark::kMillisecond);

void BM_ProjectionOnlyBaseline(benchmark::State& state) {
    const Plate& p = plate();
    for (auto _ : state) {
        double sum = 0, col = 0, row = 0;
        for (const Vec3& q : p.points)
            if (p.projection.project(q, col, row)) sum += col + row;
        benchmark::DoNotOptimize(sum);
    }
    state.SetItemsProcessed(int64_t(state.iterations()) * int64_t(p.points.size()));
}
BENCHMARK(BM_ProjectionOnlyBaseline)->Unit(benchmark::kMillisecond);

void BM_PlateColourBuild(benchmark::State& state) {
    const Plate& p = plate();
    for (auto _ : state) {
        const PlateColour field(p.linear, p.frame.truth, p.projection, p.look, p.frame.info.cloudBaseRow,
                                p.frame.info.groundRow, 1);
        benchmark::DoNotOptimize(&field);
    }
}
BENCHMARK(BM_PlateColourBuild)->Unit(benchmark::kMillisecond);

void BM_AnalysePlateFrame(benchmark::State& state) {
    const Plate& p = plate();
    const PlateFrame f{1, &p.frame.image, &p.frame.truth, double(p.frame.info.cloudBaseRow), double(p.frame.info.groundRow)};
    for (auto _ : state) benchmark::DoNotOptimize(analysePlate({f}).ground.linear.x);
}
BENCHMARK(BM_AnalysePlateFrame)->Unit(benchmark::kMillisecond);

void BM_CompareLookFigures(benchmark::State& state) {
    const Plate& p = plate();
    const ImageF alpha(p.options.width, p.options.height, 1, 1.f);
    for (auto _ : state)
        benchmark::DoNotOptimize(preview::measureLook(p.linear, alpha, p.frame.image, p.frame.truth).labInside);
}
BENCHMARK(BM_CompareLookFigures)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
