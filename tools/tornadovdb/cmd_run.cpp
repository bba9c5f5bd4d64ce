// tornadovdb run: the whole pipeline of a scene file.
#include <cstdio>
#include <string>
#include <vector>

#include "commands.h"
#include "tornado/core/log.h"
#include "tornado/pipeline/pipeline.h"
#include "tornado/scene/clip_scene.h"
#include "tornado/scene/scene.h"

namespace tornado::cli {

void printSummary(const RunSummary& s) {
    for (const auto& st : s.stages)
        logInfo("stage " + st.name +
                (st.noFrames ? ": folder readied, no frame made" : st.skipped ? ": up to date, skipped" : ": done") + " (" +
                std::to_string(st.seconds).substr(0, 5) + " s) -> " + st.dir);
    if (!s.fitJson.empty()) {
        std::printf("footage:     %s\n", s.footage.c_str());
        std::printf("silhouettes: %s/silhouette.####.png\n", s.silhouettes.c_str());
        std::printf("fit:         %s\n", s.fitJson.c_str());
        std::printf("overlays:    %s/overlay.mp4 (parameters: %s/params.png)\n", s.overlays.c_str(),
                    s.overlays.c_str());
    }
    if (s.motionFit != s.fitJson) std::printf("extended:    %s\n", s.motionFit.c_str());
    if (!s.platePattern.empty()) std::printf("clean plate: %s\n", s.platePattern.c_str());
    if (!s.cachePattern.empty()) std::printf("vdb cache:   %s\n", s.cachePattern.c_str());
    for (const auto& [name, pattern] : s.layerPatterns)  // each volume layer's sequence
        std::printf("%-12s %s\n", (name + ":").c_str(), pattern.c_str());
    if (!s.renderPattern.empty()) std::printf("renders:     %s\n", s.renderPattern.c_str());
    if (!s.renderMovie.empty()) std::printf("render movie: %s\n", s.renderMovie.c_str());
    if (!s.previewPattern.empty()) std::printf("previews:    %s\n", s.previewPattern.c_str());
    if (!s.previewMovie.empty()) std::printf("preview movie: %s\n", s.previewMovie.c_str());
    if (!s.compareDir.empty())
        std::printf("comparison:  %s/contact_sheet.png, %s/summary.md\n", s.compareDir.c_str(), s.compareDir.c_str());
    for (const std::string& m : s.compareMovies) std::printf("movie:       %s\n", m.c_str());
}

Scene loadSceneWithOverrides(const std::string& file, const std::string& out, const std::vector<std::string>& sets) {
    Scene scene = loadScene(file, sets);
    if (!out.empty()) {
        scene.outputDir = out;
        if (scene.synthetic) scene.footagePath = out + "/footage/clip.mp4";
    }
    return scene;
}

Scene sceneForClip(const std::string& clip, const std::string& out, const std::vector<std::string>& sets, bool overwrite,
                   bool write) {
    const ClipScene cs = makeClipScene(clip, out, sets);
    if (!write) return parseScene(cs.text, cs.sceneFile);
    const bool written = writeClipScene(cs, overwrite);
    logInfo(clip + ": " + cs.footage);
    std::printf("scene for %s (%s %s; to run it after editing it: tornadovdb run %s):\n%s", clip.c_str(),
                written ? "written to" : "unchanged in", cs.sceneFile.c_str(), shellQuote(cs.sceneFile).c_str(),
                cs.text.c_str());
    std::fflush(stdout);
    return loadScene(cs.sceneFile);
}

namespace {

const char* kSetHelp =
    "override a scene value, PATH=VALUE with PATH as in the scene file (render.samples=64, "
    "density.fbm.octaves=5, footage.frames=1-40, footage.frames=[1,40] for frames 1 and 40, shape.shot=2); "
    "VALUE is JSON (a number, a list, true) or else a string; an unknown PATH is named with the nearest key; "
    "repeatable";

}  // namespace

int runSceneStage(const SceneArgs& args, const std::string& stage, const std::string& out, const std::string& frames) {
    // Flags of the non-scene form would be silently ignored: refuse them, naming the way to say it.
    std::vector<std::string> stray, instead;
    for (const CLI::Option* opt : args.app->get_options()) {
        const std::string name = opt->get_name();
        if (opt->count() == 0 || name == "scene" || name == "--set" || name == "--out" || name == "--frames" ||
            name == "--help")
            continue;
        stray.push_back(name);
        // The scene key the flag sets, with the value given: what to write instead.
        if (const std::string key = sceneKeyOfFlag(name, stage); !key.empty()) {
            const std::vector<std::string>& given = opt->results();
            const std::string value = given.empty() || opt->get_type_size() == 0 ? "true" : given.back();
            instead.push_back("--set " + shellQuote(key + "=" + value));
        }
    }
    if (!stray.empty()) {
        std::string list, sets;
        for (const std::string& f : stray) list += (list.empty() ? "" : ", ") + f;
        for (const std::string& s : instead) sets += (sets.empty() ? "" : " ") + s;
        throw UsageError(stage + " " + args.file + ": " + list + (stray.size() == 1 ? " does" : " do") +
                         " not apply with a scene file (its values come from the file; only --out and --frames "
                         "override them directly); " +
                         (sets.empty() ? std::string("override a scene value with --set PATH=VALUE, PATH as in the "
                                                     "scene file")
                                       : "with a scene that is " + sets));
    }
    const Scene scene = loadSceneWithOverrides(args.file, out, args.sets);
    RunOptions options;
    options.frames = frames;
    options.only = {stage};
    if (checkOnly()) {
        plannedFrames(scene, options);  // --frames against the scene's frames
        return reportChecked(stage);
    }
    printSummary(runScene(scene, options));
    return 0;
}

std::shared_ptr<SceneArgs> addSceneArgument(CLI::App& app, const std::string& stage) {
    auto scene = std::make_shared<SceneArgs>();
    scene->app = &app;
    app.add_option("scene", scene->file,
                   "SCENE.json: run the scene's pipeline up to the " + stage +
                       " stage instead (earlier stages skip when up to date; --out, --frames and --set apply)");
    app.add_option("--set", scene->sets, std::string("with SCENE: ") + kSetHelp);
    return scene;
}

void addRunCommand(CLI::App& root) {
    registerCommand(root, "run",
                    "Run the whole pipeline of a scene file, or of a clip with the real clip's settings "
                    "(footage, segment, fit, ...); stages whose outputs are complete and were made from the "
                    "same settings are skipped",
                    [](CLI::App& app) -> Runner {
                        app.footer(helpFooter({
                                    "tornadovdb run scenes/default.json",
                                    "tornadovdb run scenes/default.json --frames 1-3 --set render.samples=16 --set density.fbm.octaves=5",
                                    "tornadovdb run scenes/default.json --set 'footage.frames=[1,40]' --only cache,render",
                                    "tornadovdb run storm.mp4 --out storm_tornado --shot 2",
                                    "tornadovdb run storm.mp4 --set shape.shot=2 --frames 1-24"}));
                        struct Args {
                            std::string scene, out, frames, shot;
                            std::vector<std::string> only, sets;
                            bool force = false, prepare = false, listFrames = false, noWait = false;
                        };
                        auto a = std::make_shared<Args>();
                        app.add_option("scene", a->scene,
                                       "scene file (JSON), or a clip to start from (a movie: mp4, mov, avi, gif, ...; "
                                       "or an image sequence, frames/frame.####.png): the real clip's settings and "
                                       "the matched view, written as OUT/scene.json and printed")
                            ->required();
                        app.add_option("--out,-o", a->out,
                                       "output folder (overrides the scene's \"output\"; for a clip, default "
                                       "./<clip name>_tornado)");
                        app.add_option("--set", a->sets, kSetHelp);
                        app.add_option("--frames", a->frames,
                                       "output frames of the per-frame stages (cache, render, preview), e.g. a farm "
                                       "chunk 31-40, within the shot the 3D stages use (--shot); the analysis stages "
                                       "always cover the scene's footage.frames");
                        app.add_option("--shot", a->shot,
                                       "the shot of the fit the 3D stages use: longest (the default) or its number "
                                       "(fit.json shots; the same as --set shape.shot=N)");
                        app.add_flag("--force", a->force,
                                     "redo every stage even when its outputs are up to date; with --frames or --only, "
                                     "exactly those frames of those stages (the analysis stages, the other stages "
                                     "and frames are kept, and redone only when out of date)");
                        app.add_option("--only", a->only,
                                       "per-frame stages to run, comma-separated (plate, cache, render, preview; "
                                       "default all the scene enables); the analysis stages before them always run, "
                                       "and the clean plate whenever the cache or the render uses it")
                            ->delimiter(',')
                            ->check(CLI::IsMember({"plate", "cache", "render", "preview"}));
                        app.add_flag("--prepare", a->prepare,
                                     "run the analysis stages (footage, segment, fit, extend) and ready the per-frame "
                                     "stage folders without rendering a frame (a render farm's first job; it bakes only "
                                     "the first frame, which an auto-framed camera frames on)");
                        app.add_flag("--no-wait", a->noWait,
                                     "when another run is writing the output folder (or frames this run writes), "
                                     "exit 6 naming it instead of waiting for it to end");
                        app.add_flag("--list-frames", a->listFrames,
                                     "print the output frames of the per-frame stages, one per line, and exit "
                                     "without running anything (a farm splits them into chunks): the frames of the "
                                     "shot the 3D stages use once the fit has run (run --prepare first for a clip "
                                     "with cuts; before it, the footage's frames, with a warning)");
                        return [a]() {
                            // A clip: its scene is made (and written, unless only the frames are listed).
                            std::vector<std::string> sets = a->sets;
                            if (!a->shot.empty()) sets.insert(sets.begin(), "shape.shot=\"" + a->shot + "\"");
                            const Scene scene = isSceneFile(a->scene)
                                                    ? loadSceneWithOverrides(a->scene, a->out, sets)
                                                    : sceneForClip(a->scene, a->out, sets, false,
                                                                   !a->listFrames && !checkOnly());
                            RunOptions options;
                            options.force = a->force;
                            options.frames = a->frames;
                            options.only = a->only;
                            options.prepare = a->prepare;
                            options.wait = !a->noWait;
                            if (checkOnly()) {
                                plannedFrames(scene, options);  // --frames against the scene's frames
                                return reportChecked("run");
                            }
                            if (a->listFrames) {
                                for (int f : plannedFrames(scene, options)) std::printf("%d\n", f);
                                return 0;
                            }
                            printSummary(runScene(scene, options));
                            return 0;
                        };
                    });
}

}  // namespace tornado::cli
