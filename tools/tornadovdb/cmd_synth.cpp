// tornadovdb synth: synthetic footage with ground truth.
#include <cstdio>

#include "commands.h"
#include "option_flags.h"
#include "tornado/core/error.h"
#include "tornado/synth/synth_clip.h"

namespace tornado::cli {

void addFootageFlags(CLI::App& app, FootageOptions& o) {
    app.add_option("--frames", o.frames, frameSpecHelp())->capture_default_str();
    app.add_option("--width", o.workingWidth,
                   "working width in pixels; frames are downscaled to it (0 = native)")
        ->capture_default_str()
        ->check(CLI::NonNegativeNumber);
    app.add_option("--fps", o.fps, "override the clip's frame rate (image sequences default to 24)")
        ->check(CLI::NonNegativeNumber);
}

void addSynthCommand(CLI::App& root) {
    registerCommand(root, "synth",
                    "Make a synthetic tornado clip with ground truth: DIR/clip.mp4 (or a PNG "
                    "sequence), DIR/truth/silhouette.####.png and DIR/truth.json",
                    [](CLI::App& app) -> Runner {
                        app.footer(helpFooter({
                                    "tornadovdb synth --out synth --size 480 --frames 48"}));
                        auto out = std::make_shared<std::string>();
                        auto o = std::make_shared<SynthOptions>();
                        auto png = std::make_shared<bool>(false);
                        app.add_option("--out,-o", *out, "output folder")->required();
                        addTableFlags(app, synthTable(), *o);
                        app.add_flag("--png", *png, "write a PNG sequence instead of an mp4");
                        return [out, o, png]() {
                            o->video = !*png;
                            const std::vector<std::string> problems = synthTable().validate(*o);
                            if (!problems.empty()) {
                                std::string msg = "invalid synthetic clip options:";
                                for (const std::string& p : problems) msg += "\n  " + p;
                                throw UsageError(msg);
                            }
                            const SynthOutputs r = writeSynthClip(*out, *o);
                            std::printf("clip: %s\ntruth: %s\ntruth parameters: %s\n", r.clip.c_str(),
                                        r.truthDir.c_str(), r.truthJson.c_str());
                            return 0;
                        };
                    });
}

}  // namespace tornado::cli
