// tornadovdb extend: a fitted sequence made any length with video textures.
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>

#include "commands.h"
#include "option_flags.h"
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
            app.footer(helpFooter({
                                "tornadovdb extend fit/fit.json --frames 240 --out extend/long.json"}));
            struct Args {
                std::string fit, out, frames, shot = "longest";
                ExtendOptions o;
            };
            auto a = std::make_shared<Args>();
            app.add_option("fit", a->fit, "fit.json from `tornadovdb fit`")->required();
            app.add_option("--frames,-n", a->frames, "output frames: a count N or the range 1-N (frames are numbered 1..N)")
                ->required();
            app.add_option("--out,-o", a->out, "output file (fit.json format)")->required();
            addTableFlags(app, extendTable(), a->o);
            app.add_option("--shot", a->shot, "the shot of the fit to extend: longest or its number (fit.json shots)")
                ->capture_default_str();
            return [a]() {
                const int frames = extendFrameCount(a->frames);
                const std::vector<std::string> problems = extendTable().validate(a->o);
                if (!problems.empty()) {
                    std::string msg = "invalid extend options:";
                    for (const std::string& p : problems) msg += "\n  " + p;
                    throw UsageError(msg);
                }
                // Fail on an unwritable folder before the work, as the other stages do.
                const std::string outDir = std::filesystem::path(a->out).parent_path().string();
                ensureOutputDir(outDir.empty() ? "." : outDir);
                const FitSequence seq = readFitShot(a->fit, a->shot);
                const auto t0 = std::chrono::steady_clock::now();
                const ExtendResult r = extendSequence(seq, frames, a->o);
                const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
                writeExtendJson(a->out, r, a->fit);
                logInfo("extend: " + std::to_string(seq.frames.size()) + " -> " + std::to_string(frames) +
                        " frames in " + std::to_string(secs) + " s");
                const ExtendStats& s = r.stats;
                // A shot shorter than the mean run cannot wait that long between jumps: say so, in
                // place of a jump cost driven below zero (a bonus) trying to.
                if (s.usableSources < a->o.meanRunFrames) {
                    char w[240];
                    std::snprintf(w, sizeof w,
                                  "extend: the shot has %s, fewer than extend.mean_run_frames (%g): it jumps every "
                                  "%.1f frames on average (%s in %d)",
                                  countOf(s.usableSources, "usable frame").c_str(), a->o.meanRunFrames,
                                  s.jumps > 0 ? double(frames) / s.jumps : double(frames),
                                  countOf(s.jumps, "jump").c_str(), frames);
                    logWarn(w);
                }
                char cost[64];
                std::snprintf(cost, sizeof cost, s.jumpCost >= 0 ? "jump cost %.4g px" : "jump bonus %.4g px",
                              std::fabs(s.jumpCost));
                std::printf("wrote %s: %s, %s, %d of %s used\n"
                            "max step %.4g px (source max %.4g px), sigma %.4g px, %s, %s\n",
                            a->out.c_str(), countOf(frames, "frame").c_str(), countOf(s.jumps, "jump").c_str(),
                            s.distinctSources, countOf(s.usableSources, "source frame").c_str(), s.outputMaxStep,
                            s.sourceMaxStep, s.sigma, cost, countOf(s.transitions, "transition").c_str());
                return 0;
            };
        });
}

}  // namespace tornado::cli
