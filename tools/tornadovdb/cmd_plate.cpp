// tornadovdb plate: the clean plate of a clip (the footage without its funnel).
#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include "commands.h"
#include "tornado/pipeline/pipeline.h"
#include "tornado/scene/clip_scene.h"
#include "tornado/scene/scene.h"

namespace tornado::cli {

void addPlateCommand(CLI::App& root) {
    registerCommand(
        root, "plate",
        "The clean plate of a clip: OUT/plate/clean.####.exr (linear RGB, #### = clip frame), the footage without "
        "its funnel and the dust at its foot: the median of the shot's other frames through the camera track where "
        "the funnel moves away, inpainted where it never leaves; the analysis stages (segment, fit) run first, or "
        "skip when up to date",
        [](CLI::App& app) -> Runner {
            app.footer(helpFooter({"tornadovdb plate storm.mp4 --out storm_tornado --frames 1-24",
                                   "tornadovdb plate scenes/default.json --frames 1,24,48",
                                   "tornadovdb plate storm.mp4 --set plate.margin=0.04 --set plate.samples=32"}));
            struct Args {
                std::string clip, out, frames;
                std::vector<std::string> sets;
            };
            auto a = std::make_shared<Args>();
            app.add_option("clip", a->clip,
                           "the clip (a movie or an image sequence, frames/frame.####.png), made a scene with the "
                           "real clip's settings as run does; or a SCENE.json")
                ->required();
            app.add_option("--out,-o", a->out,
                           "output folder (the clean plate in OUT/plate; for a clip, default ./<clip name>_tornado; "
                           "for a scene, its \"output\")");
            app.add_option("--frames", a->frames,
                           "clip frames to make, within the shot the 3D stages use (default: all of its frames)");
            app.add_option("--set", a->sets,
                           "override a scene value, PATH=VALUE as for run (plate.margin=0.04, plate.samples=32); "
                           "repeatable");
            return [a]() {
                const Scene scene = isSceneFile(a->clip) ? loadSceneWithOverrides(a->clip, a->out, a->sets)
                                                         : sceneForClip(a->clip, a->out, a->sets, false, false);
                if (!scene.renderVdb.empty())
                    throw InputError(scene.file + ": a render.vdb scene has no footage to make a clean plate of");
                if (!scene.plate.enabled)
                    throw UsageError("plate.enabled is false in the scene: nothing to make (--set plate.enabled=true)");
                RunOptions options;
                options.frames = a->frames;
                options.only = {"plate"};
                // --frames against the scene's frames before any stage runs.
                plannedFrames(scene, options);
                if (checkOnly()) return reportChecked("plate");
                printSummary(runScene(scene, options));
                return 0;
            };
        });
}

}  // namespace tornado::cli
