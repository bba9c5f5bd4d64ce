// Writes the preview benchmark's fit.json without running the fitter: the synthetic clip's true
// funnel parameters (renderSynthFrame(...).info.params) for frames 1..N.
// usage: make_bench_fit OUT.json [FRAMES=24] [SEGMENTS=10]
#include <cstdio>
#include <cstdlib>
#include <exception>

#include "tornado/fit/fit_io.h"
#include "tornado/synth/synth_clip.h"

int main(int argc, char** argv) {
    if (argc < 2) {
        std::fprintf(stderr, "usage: make_bench_fit OUT.json [FRAMES=24] [SEGMENTS=10]\n");
        return 2;
    }
    try {
        const int frames = argc > 2 ? std::atoi(argv[2]) : 24;
        const int segments = argc > 3 ? std::atoi(argv[3]) : 10;
        tornado::SynthOptions synth;
        tornado::FitSequence seq;
        seq.imageWidth = synth.width;
        seq.imageHeight = synth.height;
        seq.fps = synth.fps;
        seq.segments = segments;
        seq.sourceClip = "synthetic (make_bench_fit)";
        for (int f = 1; f <= frames; ++f) {
            tornado::FitFrame ff;
            ff.frame = f;
            ff.params = tornado::renderSynthFrame(synth, f).info.params.resampled(segments);
            ff.iou = 1;
            seq.frames.push_back(ff);
        }
        tornado::writeFitJson(argv[1], seq);
        return 0;
    } catch (const std::exception& e) {
        std::fprintf(stderr, "make_bench_fit: error: %s\n", e.what());
        return 3;
    }
}
