// tornadovdb init: the scene for a clip, written and printed, nothing run.
#include <memory>
#include <string>
#include <vector>

#include "commands.h"

namespace tornado::cli {

void addInitCommand(CLI::App& root) {
    registerCommand(root, "init",
                    "Write the scene for a clip (the real clip's settings, the matched view) as "
                    "OUT/scene.json and print it, to edit before `tornadovdb run OUT/scene.json`",
                    [](CLI::App& app) -> Runner {
                        app.footer(helpFooter({
                                    "tornadovdb init storm.mp4 --out storm_tornado --set render.samples=64"}));
                        struct Args {
                            std::string clip, out;
                            std::vector<std::string> sets;
                            bool force = false;
                        };
                        auto a = std::make_shared<Args>();
                        app.add_option("clip", a->clip,
                                       "the clip: a movie (mp4, mov, avi, gif, ...) or an image sequence "
                                       "(frames/frame.####.png)")
                            ->required();
                        app.add_option("--out,-o", a->out, "output folder (default ./<clip name>_tornado)");
                        app.add_option("--set", a->sets,
                                       "a scene value other than the default, PATH=VALUE (render.samples=16); "
                                       "repeatable");
                        app.add_flag("--force", a->force, "overwrite an OUT/scene.json that holds another scene");
                        return [a]() {
                            sceneForClip(a->clip, a->out, a->sets, a->force, !checkOnly());
                            if (checkOnly()) return reportChecked("init");
                            return 0;
                        };
                    });
}

}  // namespace tornado::cli
