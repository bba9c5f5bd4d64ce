// tornadovdb extend: a fitted sequence made any length with video textures.
#include <chrono>
#include <cstdio>
#include <filesystem>

#include "commands.h"
#include "tornado/core/atomic_file.h"
#include "tornado/core/log.h"
#include "tornado/motion/video_texture.h"

namespace tornado::cli {

void addExtendCommand(CLI::App& root) {
    registerCommand(
        root, "extend",
        "Extend fit.json to N frames with video-texture loops in shape-parameter space; writes a "
        "fit.json-compatible file with per-frame provenance (\"extend\" keys)",
        [](CLI::App& app) -> Runner {
            struct Args {
                std::string fit, out;
                int frames = 0;
                ExtendOptions o;
            };
            auto a = std::make_shared<Args>();
            app.add_option("fit", a->fit, "fit.json from `tornadovdb fit`")->required();
            app.add_option("--frames,-n", a->frames, "output frame count")->required()->check(CLI::Range(1, 10000000));
            app.add_option("--out,-o", a->out, "output file (fit.json format)")->required();
            app.add_option("--seed", a->o.seed, "random seed")->capture_default_str();
            app.add_option("--alpha", a->o.alpha, "future-cost discount in (0,1)")
                ->capture_default_str()
                ->check(CLI::Range(1e-6, 0.999999));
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
                // Fail on an unwritable folder before the work, as the other stages do.
                const std::string outDir = std::filesystem::path(a->out).parent_path().string();
                ensureOutputDir(outDir.empty() ? "." : outDir);
                const FitSequence seq = readFitJson(a->fit);
                const auto t0 = std::chrono::steady_clock::now();
                const ExtendResult r = extendSequence(seq, a->frames, a->o);
                const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
                writeExtendJson(a->out, r, a->fit);
                logInfo("extend: " + std::to_string(seq.frames.size()) + " -> " + std::to_string(a->frames) +
                        " frames in " + std::to_string(secs) + " s");
                const ExtendStats& s = r.stats;
                std::printf("wrote %s: %d frames, %d jumps, %d of %d source frames used\n"
                            "max step %.4g px (source max %.4g px), sigma %.4g, %d transitions\n",
                            a->out.c_str(), a->frames, s.jumps, s.distinctSources, s.usableSources,
                            s.outputMaxStep, s.sourceMaxStep, s.sigma, s.transitions);
                return 0;
            };
        });
}

}  // namespace tornado::cli
