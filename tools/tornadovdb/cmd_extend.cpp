// tornadovdb extend: a fitted sequence made any length with video textures.
#include <chrono>
#include <cstdio>
#include <filesystem>

#include "commands.h"
#include "tornado/core/atomic_file.h"
#include "tornado/core/error.h"
#include "tornado/core/log.h"
#include "tornado/motion/video_texture.h"

namespace tornado::cli {

namespace {

// --frames N or 1-N: the extended sequence is always numbered 1..N.
int extendFrameCount(const std::string& spec) {
    const std::string body = spec.rfind("1-", 0) == 0 ? spec.substr(2) : spec;
    size_t used = 0;
    long long n = -1;
    try {
        n = std::stoll(body, &used);
    } catch (const std::exception&) {
        used = 0;
    }
    if (body.empty() || used != body.size() || n < 1 || n > 10000000)
        throw UsageError("--frames: found '" + spec +
                         "', expected a frame count N or the range 1-N with 1 <= N <= 10000000 (the extended "
                         "sequence is numbered 1..N)");
    return int(n);
}

}  // namespace

void addExtendCommand(CLI::App& root) {
    registerCommand(
        root, "extend",
        "Extend fit.json to N frames with video-texture loops in shape-parameter space; writes a "
        "fit.json-compatible file with per-frame provenance (\"extend\" keys)",
        [](CLI::App& app) -> Runner {
            struct Args {
                std::string fit, out, frames;
                ExtendOptions o;
            };
            auto a = std::make_shared<Args>();
            app.add_option("fit", a->fit, "fit.json from `tornadovdb fit`")->required();
            app.add_option("--frames,-n", a->frames, "output frames: a count N or the range 1-N (frames are numbered 1..N)")
                ->required();
            app.add_option("--out,-o", a->out, "output file (fit.json format)")->required();
            app.add_option("--seed", a->o.seed, "random seed")->capture_default_str();
            app.add_option("--alpha", a->o.alpha, "future-cost discount in [0,1) (0 = no future cost: play then gets stuck in short loops by the clip's end)")
                ->capture_default_str()
                ->check(CLI::Range(0.0, 0.999999));
            app.add_option("--sigma-factor", a->o.sigmaFactor,
                           "transition temperature sigma as a multiple of the mean frame distance (larger = more "
                           "varied jumps)")
                ->capture_default_str()
                ->check(CLI::Range(1e-4, 100.0));
            app.add_option("--mean-run", a->o.meanRunFrames, "target mean frames between jumps")
                ->capture_default_str()
                ->check(CLI::Range(1.5, 1e6));
            app.add_option("--blend", a->o.blendFrames, "minimum frames a jump's offset eases out over")
                ->capture_default_str()
                ->check(CLI::Range(1, 1000));
            app.add_option("--min-jump", a->o.minJumpFrames, "minimum jump length in source frames")
                ->capture_default_str()
                ->check(CLI::Range(1, 100000));
            return [a]() {
                const int frames = extendFrameCount(a->frames);
                // Fail on an unwritable folder before the work, as the other stages do.
                const std::string outDir = std::filesystem::path(a->out).parent_path().string();
                ensureOutputDir(outDir.empty() ? "." : outDir);
                const FitSequence seq = readFitJson(a->fit);
                const auto t0 = std::chrono::steady_clock::now();
                const ExtendResult r = extendSequence(seq, frames, a->o);
                const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
                writeExtendJson(a->out, r, a->fit);
                logInfo("extend: " + std::to_string(seq.frames.size()) + " -> " + std::to_string(frames) +
                        " frames in " + std::to_string(secs) + " s");
                const ExtendStats& s = r.stats;
                std::printf("wrote %s: %d frames, %d jumps, %d of %d source frames used\n"
                            "max step %.4g px (source max %.4g px), sigma %.4g px, jump cost %.4g px, "
                            "%d transitions\n",
                            a->out.c_str(), frames, s.jumps, s.distinctSources, s.usableSources,
                            s.outputMaxStep, s.sourceMaxStep, s.sigma, s.jumpCost, s.transitions);
                return 0;
            };
        });
}

}  // namespace tornado::cli
